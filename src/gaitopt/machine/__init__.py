"""The machine layer: the frozen model, its validation, readers and writers, standard machines.

- :mod:`~gaitopt.machine.model`: :class:`Machine`, :class:`Leg`, :class:`Joint`, :class:`Link`,
  :class:`Inertial` (frozen dataclasses, validated on construction);
- :mod:`~gaitopt.machine.urdf` and :mod:`~gaitopt.machine.urdf_writer`: URDF in and out;
- :mod:`~gaitopt.machine.toml_io`: the ``[machine]`` table of TOML files, in and out;
- :mod:`~gaitopt.machine.load`: :func:`load_machine` for any of these files;
- :mod:`~gaitopt.machine.generators`: standard machines (hexapods, the paper's Cartesian machine).

Nothing here imports from a layer above (mechanics, gait, optimize, ...).
"""
from .generators import box_inertial, cartesian_hexapod, hexapod, mixed_hexapod, rod_inertial
from .load import load_machine
from .model import Inertial, Joint, Leg, Link, Machine
from .toml_io import dump_machine_toml, load_machine_toml, machine_from_table, machine_to_table
from .urdf import example_robot_data_path, example_robot_data_root, load_urdf, load_urdf_string
from .urdf_writer import machine_to_urdf

__all__ = ["Inertial", "Joint", "Leg", "Link", "Machine", "load_machine", "load_urdf", "load_urdf_string",
           "machine_to_urdf", "machine_from_table", "machine_to_table", "dump_machine_toml", "load_machine_toml",
           "example_robot_data_path", "example_robot_data_root", "hexapod", "cartesian_hexapod", "mixed_hexapod", "box_inertial",
           "rod_inertial"]
