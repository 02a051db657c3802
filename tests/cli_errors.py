"""Test helper: a command refused as every command refuses bad input, in one line on stderr with exit code 2."""


def one_line(r, *needles, decoder_noise=False):
    """Assert ``r`` (a CompletedProcess) exited 2 with one stderr line, no traceback, holding every needle."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    if decoder_noise:  # libpng reports a damaged image on stderr itself while verify decodes the forged rows
        lines = [x for x in lines if not x.startswith("libpng error")]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]
