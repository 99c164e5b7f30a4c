r"""Dynamic Movement Primitives: the nominal knife path of the paper (section IV-A).

A discrete DMP (Ijspeert, Nakanishi, Hoffmann, Pastor, Schaal 2013, "Dynamical movement
primitives: learning attractor models for motor behaviors", Neural Computation 25(2))
per dimension, with the scaled velocity :math:`z = \tau \dot y`:

.. math::

    \tau \dot z = \alpha_z (\beta_z (g - y) - z) + f(x), \qquad
    \tau \dot y = z, \qquad
    \tau \dot x = -\alpha_x x.

This is the paper's equation (1), :math:`\tau\ddot y = \alpha_z(\beta_z(g - y) - \dot y) + f`,
read with :math:`\dot y` standing for the scaled velocity :math:`z` (so that changing
:math:`\tau` only rescales time); in physical units it is
:math:`\tau^2 \ddot y = \alpha_z(\beta_z (g - y) - \tau \dot y) + f`. The phase is solved in
closed form, :math:`x(t) = \exp(-\alpha_x t / \tau)` (equation (3)), and the forcing term is
equation (2) with a choice of spatial scaling :math:`s`:

.. math::

    f(x) = \frac{\sum_i \psi_i(x) w_i}{\sum_i \psi_i(x)} \, x \, s, \qquad
    \psi_i(x) = \exp(-h_i (x - c_i)^2).

Units are SI: positions in metres (or whatever unit the demonstration is in), time in
seconds, angles in radians. :math:`f` has the unit of :math:`y`; with ``scaling="paper"``
the weights are dimensionless.

Integration. Between two ticks the transformation system is a linear ODE driven by
:math:`u(t) = \alpha_z \beta_z g + f(x(t))`. Each tick solves that ODE exactly with
:math:`u` interpolated linearly between the ticks (an exponential integrator with
first-order hold); the phase is exact. There is no step-size stability limit and the only
discretisation error is that of the linear interpolation of :math:`f` (second order in
dt): on a 12 cm, 2 s demonstration a 100 Hz rollout is within 10 micrometres of a 10 kHz
one. :meth:`DMP.rollout` and :meth:`DMP.step` run the very same
kernel, so stepping with a zero offset reproduces a rollout bit for bit.

:class:`CartesianDMP` adds the orientation DMP of Ude, Nemec, Petrič, Morimoto 2014
("Orientation in Cartesian space dynamic movement primitives", ICRA 2014).

Modules: :mod:`~edgecut.dmp.discrete` (:class:`DMP`), :mod:`~edgecut.dmp.cartesian`
(:class:`CartesianDMP`), :mod:`~edgecut.dmp.trajectory` (:class:`Trajectory`),
:mod:`~edgecut.dmp.base` (configuration, weight regression and the JSON format shared by
both), :mod:`~edgecut.dmp.integration` (the exact one-tick map and the runners),
:mod:`~edgecut.dmp.basis`, :mod:`~edgecut.dmp.quaternion`,
:mod:`~edgecut.dmp.demonstration` and :mod:`~edgecut.dmp.checks`.
"""

from __future__ import annotations

from edgecut.dmp.base import FORMAT_VERSION, METHODS, SCALINGS
from edgecut.dmp.cartesian import CartesianDMP
from edgecut.dmp.discrete import DMP
from edgecut.dmp.trajectory import Trajectory

__all__ = [
    "FORMAT_VERSION",
    "METHODS",
    "SCALINGS",
    "CartesianDMP",
    "DMP",
    "Trajectory",
]
