#!/usr/bin/env bash
# Idempotent set-up for scod-bench on Debian 12 (bookworm) or 13 (trixie).
#   1. the CPU Vulkan driver SAPIEN needs (Mesa lavapipe >= 24.3),
#   2. a virtual environment in .venv built from the machine's Python 3.11,
#   3. torch==2.13.0 (pinned: an unpinned torch pulls a multi-GB CUDA build),
#   4. the package with its [sim,train,dev,cluster] extras, under constraints/v1.txt (the versions that shape the data),
#   5. Debian's chromium and chromium-driver, for the test suite's browser test of the rendered leaderboard,
#   6. Debian's qemu-user and binutils, for the test suite's cross-CPU check (tests/test_portability.py).
# Re-running it does nothing that is already done.


ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
TORCH_PIN="torch==2.13.0"
MESA_MIN="24.3"

say() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] error: %s\n' "$*" >&2; exit 1; }

mesa_version() {
  dpkg-query -W -f='${Status} ${Version}\n' mesa-vulkan-drivers 2>/dev/null \
    | awk '$3=="installed"{print $4}' | sed -E 's/^[0-9]+://; s/[-+~].*//'
}

version_ge() { [ "$(printf '%s\n%s\n' "$2" "$1" | sort -V | head -n1)" = "$2" ]; }

apt_source_files() {
  # The machine's configured apt source files that exist (sources.list, one-line .list and deb822 .sources
  # under sources.list.d), not disabled copies. APT_ETC overrides /etc/apt (tests).
  local f etc="${APT_ETC:-/etc/apt}"
  for f in "$etc/sources.list" "$etc"/sources.list.d/*.list "$etc"/sources.list.d/*.sources; do
    [ -f "$f" ] && printf '%s\n' "$f"
  done
  return 0
}

backports_line() {
  # backports_line CODENAME FILE...: a one-line apt source for CODENAME-backports built from the first
  # enabled "deb" entry for suite CODENAME in FILE... (one-line .list or deb822 .sources format), reusing
  # its URI and its signed-by keyring, so the machine's own mirror serves backports. Fails if none.
  local codename="$1"; shift
  awk -v want="$codename" '
    function emit(uri, key) {
      opts = (key != "" && key !~ /BEGIN PGP/) ? "[signed-by=" key "] " : ""
      print "deb " opts uri " " want "-backports main"; found = 1; exit
    }
    function flush(   n, s, i, u) {
      if (types ~ /(^|[ \t])deb([ \t]|$)/ && tolower(enabled) != "no" && uris != "") {
        n = split(suites, s, /[ \t]+/)
        for (i = 1; i <= n; i++) if (s[i] == want) { split(uris, u, /[ \t]+/); emit(u[1], signed) }
      }
      types = uris = suites = signed = enabled = ""; field = ""
    }
    FNR == 1 { flush(); deb822 = (FILENAME ~ /\.sources$/) }
    deb822 {
      if ($0 ~ /^[ \t]*#/) next
      if ($0 ~ /^[ \t]*$/) { flush(); next }
      if ($0 ~ /^[ \t]/) { next }                       # continuation (e.g. an inline key): skip
      k = tolower($0); sub(/:.*/, "", k); v = $0; sub(/^[^:]*:[ \t]*/, "", v); sub(/[ \t]+$/, "", v)
      if (k == "types") types = v; else if (k == "uris") uris = v; else if (k == "suites") suites = v
      else if (k == "signed-by") signed = v; else if (k == "enabled") enabled = v
      next
    }
    {
      line = $0; sub(/#.*/, "", line)
      if (line !~ /^[ \t]*deb[ \t]/) next
      key = ""
      if (match(line, /\[[^]]*\]/)) {
        o = substr(line, RSTART + 1, RLENGTH - 2); line = substr(line, 1, RSTART - 1) " " substr(line, RSTART + RLENGTH)
        n = split(o, kv, /[ \t]+/)
        for (i = 1; i <= n; i++) if (kv[i] ~ /^signed-by=/) { key = kv[i]; sub(/^signed-by=/, "", key) }
      }
      n = split(line, w, /[ \t]+/); j = 0
      for (i = 1; i <= n; i++) if (w[i] != "") f[++j] = w[i]
      if (j >= 3 && f[3] == want) emit(f[2], key)
    }
    END { if (!found) flush(); if (!found) exit 1 }
  ' "$@"
}

install_vulkan() {
  local have
  have="$(mesa_version || true)"
  if [ -n "$have" ] && version_ge "$have" "$MESA_MIN"; then
    say "Mesa Vulkan drivers $have present (>= $MESA_MIN)"
    return
  fi
  [ -r /etc/os-release ] || die "cannot read /etc/os-release; install Mesa lavapipe >= $MESA_MIN (package mesa-vulkan-drivers) by hand"
  # shellcheck disable=SC1091
  . /etc/os-release
  if [ "${ID:-}" != "debian" ]; then
    die "unsupported OS '${ID:-unknown}': install a Vulkan driver for SAPIEN (Mesa lavapipe >= $MESA_MIN, or a GPU driver) and libvulkan1, then re-run"
  fi
  if [ "$(id -u)" -ne 0 ]; then
    die "need root to install mesa-vulkan-drivers >= $MESA_MIN (Debian ${VERSION_CODENAME:-?}); run this as root or install it yourself, then re-run"
  fi
  export DEBIAN_FRONTEND=noninteractive
  case "${VERSION_CODENAME:-}" in
    bookworm)
      local list=/etc/apt/sources.list.d/scod-bench-bookworm-backports.list line
      # shellcheck disable=SC2046
      if ! grep -qs "bookworm-backports" $(apt_source_files); then
        # shellcheck disable=SC2046
        line="$(backports_line bookworm $(apt_source_files))" \
          || die "no 'deb ... bookworm' entry in the apt sources to derive bookworm-backports from; add bookworm-backports yourself (or install mesa-vulkan-drivers >= $MESA_MIN), then re-run"
        say "adding bookworm-backports source ($list): $line"
        echo "$line" > "$list.tmp"
        mv "$list.tmp" "$list"
      fi
      apt-get update -qq
      apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >/dev/null
      ;;
    trixie)
      apt-get update -qq
      apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
      ;;
    *)
      die "Debian '${VERSION_CODENAME:-unknown}' is not supported: install mesa-vulkan-drivers >= $MESA_MIN yourself, then re-run"
      ;;
  esac
  have="$(mesa_version || true)"
  { [ -n "$have" ] && version_ge "$have" "$MESA_MIN"; } \
    || die "mesa-vulkan-drivers ${have:-missing} is older than $MESA_MIN after install; install a newer Mesa by hand"
  say "installed Mesa Vulkan drivers $have"
}

find_python311() {
  local c
  for c in python3.11 python3; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
      command -v "$c"; return
    fi
  done
  return 1
}

make_venv() {
  if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    return
  fi
  local py
  py="$(find_python311)" || die "Python 3.11 not found (the pinned torch wheel is for 3.11): install python3.11 and re-run"
  say "creating $VENV with $py"
  rm -rf "$VENV"
  "$py" -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
}

install_packages() {
  local stamp="$VENV/.scod-bench-installed"
  local key
  key="$(cat "$ROOT/pyproject.toml" "$ROOT/scripts/setup.sh" "$ROOT/constraints/v1.txt" | sha256sum | cut -c1-16)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$key" ] \
     && "$VENV/bin/python" -c 'import scod_bench, torch, sapien, mani_skill' 2>/dev/null; then
    say "Python packages up to date"
    return
  fi
  say "installing $TORCH_PIN (CPU build)"
  "$VENV/bin/pip" install -q "$TORCH_PIN"
  say "installing scod-bench[sim,train,dev,cluster]"
  # Constrain torch so no extra can pull another (CUDA) build, and pin what touches generated bytes.
  local cons
  cons="$(mktemp)"
  { echo "$TORCH_PIN"; grep -v '^#' "$ROOT/constraints/v1.txt"; } > "$cons"
  PIP_CONSTRAINT="$cons" "$VENV/bin/pip" install -q -e "$ROOT[sim,train,dev,cluster]"
  rm -f "$cons"
  echo "$key" > "$stamp"
}

install_browser() {
  if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
    say "chromium and chromedriver present"
    return
  fi
  if [ "$(id -u)" -ne 0 ]; then
    die "need root to install chromium and chromium-driver (the test suite's browser test); run this as root or install them yourself, then re-run"
  fi
  say "installing chromium and chromium-driver (browser test of the leaderboard page)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null \
    || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; }
}

install_cpu_check_tools() {
  if command -v qemu-x86_64 >/dev/null 2>&1 && command -v objdump >/dev/null 2>&1; then
    say "qemu-x86_64 and objdump present"
    return
  fi
  if [ "$(id -u)" -ne 0 ]; then
    die "need root to install qemu-user and binutils (the test suite's cross-CPU check); run this as root or install them yourself, then re-run"
  fi
  say "installing qemu-user and binutils (cross-CPU check: an emulated CPU model, the disassembler)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq qemu-user binutils >/dev/null \
    || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq qemu-user binutils >/dev/null; }
}

main() {
  set -euo pipefail
  install_vulkan
  make_venv
  install_packages
  install_browser
  install_cpu_check_tools
  say "ready: $VENV"
}

# Sourcing the script (tests) defines the functions without running anything.
if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  main "$@"
fi
