//! Terrain cost maps and local foothold cost models (issue 3).
