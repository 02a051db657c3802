"""Tools over the stages: the main job (demo), the immovable-object map, qualitative grids, examples, doctor."""
