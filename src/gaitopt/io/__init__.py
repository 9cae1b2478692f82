"""Machine input and output: URDF files and the ``[machine]`` table of TOML files."""
