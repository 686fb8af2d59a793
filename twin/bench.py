"""Assemble the MuJoCo model of the single-axis bench from a parameter set.

``models/bench.xml`` holds the fixed structure (motor, master and slave pistons, load);
this module adds the two hose lines of the closed circuit with :class:`mujoco.MjSpec`
and writes every mass, stiffness, damping and friction level from
:class:`~twin.params.BenchParams`.

Discretisation (a "Pi" lumped line, N segments per line)
--------------------------------------------------------
Each line is cut into N segments of length l = L/N. The water of a segment has mass
m_s = rho A_h l; its compliance is a tendon spring of stiffness k_s = K_eff A_h / l in
hose coordinates (fluid displacement along the hose, m). Segment masses are lumped at
the N+1 nodes: the N-1 interior nodes are fluid bodies ``hoseA_i`` / ``hoseB_i`` with
mass m_s; the two end nodes are the pistons, which carry half a segment of each line,
reflected through the area ratio r = A_p / A_h as m_s/2 r^2. With N = 1 this is exactly
the paper's two-mass oscillator (m_A, m_B, k_Hyd). Fixed tendons express volume
conservation at the ports, e.g. for the annulus line (A) and bore line (B)::

    hoseA_0 = r_a x_master - a_1        ...   hoseA_{N-1} = a_{N-1} - r_a x_slave
    hoseB_0 = -r_b x_master - b_1       ...   hoseB_{N-1} = b_{N-1} + r_b x_slave

so a tendon's length is the compressed volume of its segment over A_h, and its
pressure is p0 + k_s * length / A_h.

Wall friction of the water is joint damping on every node, reflected by r^2 (linear)
and r^3 (quadratic) at the pistons: F_h = 8 pi mu l v_h + q l v_h|v_h|, the laminar
Poiseuille term plus a quadratic term q fitted (least squares, once, from rho, mu and
D) to the Blasius law F = A_h (l/D) rho f v^2 / 2, f = 0.3164 Re^-1/4, over the hose
velocities of normal operation. At the paper's speeds the water reaches Re ~ 1e4, so
the turbulent part dominates. MuJoCo's ``dampingpoly`` integrates it natively.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from models import BENCH_XML

from .params import BenchParams

_BLASIUS = 0.3164


def wall_friction_quadratic(rho: float, mu: float, D: float, A_h: float, v_max: float) -> float:
    """Quadratic wall-friction coefficient per metre of hose, N s^2/m^3.

    Least-squares fit of ``8 pi mu v + q v^2`` to ``max(laminar, Blasius)`` over hose
    velocities 0..``v_max`` (m/s), the laminar term held at its exact value.
    """
    v = np.linspace(1e-4, max(v_max, 1e-3), 200)
    lam = 8.0 * math.pi * mu * v
    Re = rho * v * D / mu
    blasius = A_h / D * rho * v ** 2 / 2.0 * _BLASIUS * Re ** -0.25
    target = np.maximum(lam, blasius) - lam
    return max(0.0, float(np.sum(target * v ** 2) / np.sum(v ** 4)))


@dataclass
class BenchModel:
    """A compiled bench: the MuJoCo model plus the names and per-dof coefficients
    the plant needs in its loop."""

    params: BenchParams
    model: mujoco.MjModel
    spec: mujoco.MjSpec
    dof_master: int
    dof_slave: int
    tendons_A: list[int]
    tendons_B: list[int]
    k_seg_h: float
    """segment stiffness in hose coordinates, N/m"""
    A_h: float
    c_seal: np.ndarray
    """seal viscous damping per dof, N s/m, shape (nv,)"""
    c_lam: np.ndarray
    """laminar wall friction per dof, N s/m, shape (nv,)"""
    c_quad: np.ndarray
    """turbulent (quadratic) wall friction per dof, F = c_quad v|v|, N s^2/m^2, shape (nv,)"""
    qpos_per_x: np.ndarray
    """qpos of the relaxed chain per metre of piston position, shape (nq,)"""

    def relaxed_qpos(self, x: float) -> np.ndarray:
        """Joint positions with both pistons at ``x`` (m) and every hose segment relaxed."""
        return self.qpos_per_x * x


def build_spec(params: BenchParams) -> mujoco.MjSpec:
    """Return the bench as an editable :class:`mujoco.MjSpec` (hose lines included)."""
    p = params.validate()
    spec = mujoco.MjSpec.from_file(str(BENCH_XML))
    N = p.hose.segments
    A_h = p.hose.A_h_m2
    l_seg = p.hose.length_m / N
    m_seg = p.fluid.rho_kg_m3 * A_h * l_seg
    k_seg = p.hose.K_eff_Pa(p.fluid) * A_h / l_seg

    spec.option.timestep = p.sim.Ts_s / p.sim.substeps

    # pistons: own mass plus half a segment of each line, reflected by r^2
    def piston_mass(cyl, m_extra=0.0):
        r_a = cyl.A_annulus_m2 / A_h
        r_b = cyl.A_bore_m2 / A_h
        return cyl.m_piston_kg + m_extra + 0.5 * m_seg * (r_a ** 2 + r_b ** 2)

    spec.geom("master_piston").mass = piston_mass(p.master)
    spec.geom("slave_piston").mass = piston_mass(p.slave, p.load.m_kg)

    # hose lines: N-1 interior fluid nodes per line
    world = spec.worldbody
    for line, y in (("A", 0.06), ("B", -0.06)):
        for i in range(1, N):
            xpos = -0.45 + 0.9 * i / N
            b = world.add_body(name=f"hose{line}_{i}", pos=[xpos, y, 0.0])
            b.add_joint(name=f"hose{line}_{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
            b.add_geom(name=f"hose{line}_{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                       size=[0.012, 0, 0], mass=m_seg, material="water")
        # the hose itself, drawn as a static tube
        world.add_geom(name=f"hose{line}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                       fromto=[-0.45, y, 0, 0.45, y, 0], size=[0.006, 0, 0], material="hose")

    for line, A_m, A_s, sign in (("A", p.master.A_annulus_m2, p.slave.A_annulus_m2, 1.0),
                                 ("B", p.master.A_bore_m2, p.slave.A_bore_m2, -1.0)):
        r_m, r_s = A_m / A_h, A_s / A_h
        for i in range(N):
            t = spec.add_tendon(name=f"hose{line}_{i}")
            t.stiffness = [k_seg, 0.0, 0.0]
            t.springlength = [0.0, 0.0]
            # upstream end of segment i: master port or fluid node i
            wrap_in = ("master", sign * r_m) if i == 0 else (f"hose{line}_{i}", 1.0)
            wrap_out = ("slave", -sign * r_s) if i == N - 1 else (f"hose{line}_{i + 1}", -1.0)
            for joint, coef in (wrap_in, wrap_out):
                t.wrap_joint(joint, coef)

    load = spec.tendon("load")
    load.stiffness = [p.load.k_L_N_m, 0.0, 0.0]
    load.damping = [p.load.c_L_Ns_m, 0.0, 0.0]
    load.springlength = [0.0, 0.0]

    motor = spec.actuator("motor")
    motor.gainprm[0] = p.motor.k_Gtr_N_m
    motor.biasprm[1] = -p.motor.k_Gtr_N_m
    motor.biasprm[2] = -p.motor.c_Gtr_Ns_m
    motor.dynprm[0] = p.motor.tau_s

    for name, fr in (("master", p.friction_master), ("slave", p.friction_slave)):
        j = spec.joint(name)
        j.frictionloss = fr.F_s_N
        j.solref_friction = [p.sim.friction_solref_s, 1.0]
        j.solimp_friction = [p.sim.friction_solimp, p.sim.friction_solimp, 0.001, 0.5, 2.0]
    return spec


def build(params: BenchParams) -> BenchModel:
    """Compile the bench for ``params`` and precompute the loop coefficients."""
    spec = build_spec(params)
    model = spec.compile()
    p = params
    N = p.hose.segments
    A_h = p.hose.A_h_m2
    D = p.hose.d_inner_m
    l_seg = p.hose.length_m / N
    rho, mu = p.fluid.rho_kg_m3, p.fluid.mu_Pa_s
    nv = model.nv
    dof = {model.joint(j).name: int(model.jnt_dofadr[j]) for j in range(model.njnt)}

    c_seal = np.zeros(nv)
    c_seal[dof["master"]] = p.friction_master.c_v_Ns_m
    c_seal[dof["slave"]] = p.friction_slave.c_v_Ns_m

    # wall friction per node: (dof, length of water it carries, ratio hose/dof velocity)
    contrib: list[tuple[int, float, float]] = []
    for line, Am, As in (("A", p.master.A_annulus_m2, p.slave.A_annulus_m2),
                         ("B", p.master.A_bore_m2, p.slave.A_bore_m2)):
        contrib.append((dof["master"], l_seg / 2, Am / A_h))
        contrib.append((dof["slave"], l_seg / 2, As / A_h))
        for i in range(1, N):
            contrib.append((dof[f"hose{line}_{i}"], l_seg, 1.0))
    c_lam = np.zeros(nv)
    c_quad = np.zeros(nv)
    v_fit = p.sim.wall_friction_fit_v_m_s * max(c.A_bore_m2 for c in (p.master, p.slave)) / A_h
    q_per_len = wall_friction_quadratic(rho, mu, D, A_h, v_fit)
    for d_, l, r in contrib:
        # hose velocity v_h = r v; force on the dof r F_h(v_h)
        c_lam[d_] += 8.0 * math.pi * mu * l * r ** 2
        c_quad[d_] += q_per_len * l * r ** 3

    qpos_per_x = np.zeros(model.nq)
    qpos_per_x[model.joint("master").qposadr[0]] = 1.0
    qpos_per_x[model.joint("slave").qposadr[0]] = 1.0
    for line, A, sign in (("A", p.master.A_annulus_m2, 1.0), ("B", p.master.A_bore_m2, -1.0)):
        for i in range(1, N):
            qpos_per_x[model.joint(f"hose{line}_{i}").qposadr[0]] = sign * A / A_h

    model.dof_damping[:] = c_seal + c_lam
    model.dof_dampingpoly[:, 0] = c_quad
    model.dof_dampingpoly[:, 1] = 0.0
    return BenchModel(
        params=p, model=model, spec=spec, dof_master=dof["master"], dof_slave=dof["slave"],
        tendons_A=[model.tendon(f"hoseA_{i}").id for i in range(N)],
        tendons_B=[model.tendon(f"hoseB_{i}").id for i in range(N)],
        k_seg_h=p.hose.K_eff_Pa(p.fluid) * A_h / l_seg, A_h=A_h,
        c_seal=c_seal, c_lam=c_lam, c_quad=c_quad, qpos_per_x=qpos_per_x)
