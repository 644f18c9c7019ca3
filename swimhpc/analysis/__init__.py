"""Phase diagrams and figures from merged cubes."""
