r"""Symbolic derivation (sympy) of the Lagrange terms of each leg type; generates numeric code.

The open counterpart of the paper's Maple step (eq. 7, 8). For each leg type, in the leg frame
``E = [e, f, g]`` (the body frames of :mod:`workbench.robots.legs` written in leg coordinates),

* the kinetic energy of every body of the leg,
  ``T_b = 1/2 m_b |v_cb|^2 + 1/2 w_b^T I_b w_b`` with ``c_b = o_b + R_b com_b``,
  ``w_b`` the body-axes angular velocity from ``R_b^T dR_b/dt`` (so the full inertia tensor
  ``I_b`` in body axes enters, with its products of inertia),
* the potential energy ``V_b = m_b gamma . c_b`` with ``gamma = g E^T e_z`` (gravity along -z in
  world axes, written in the leg frame),
* for the platform leg, the platform and payload as a translating mass ``m_P`` at the platform
  point ``P_i(theta_i)`` (the platform keeps its orientation: no rotational energy),

and the Euler-Lagrange expression of the leg's three coordinates ``theta_i = (q, phi2, phi3)``,

``tau_j = d/dt dL/dthetadot_j - dL/dtheta_j
        = sum_k (d2L/dthetadot_j dtheta_k) thetadot_k + (d2L/dthetadot_j dthetadot_k) thetaddot_k
          - dL/dtheta_j``,

is differentiated symbolically, the expanded terms are grouped by their state-dependent factor
(the parameter combinations become scalar coefficients), common subexpressions are eliminated and
code is written to :mod:`workbench.analysis.lagrange_generated` (committed;
``tests/test_dynamics.py`` checks that regenerating gives the same file). The loop closures
(eq. 9, 10) and the multipliers are handled numerically in :mod:`workbench.analysis.dynamics`
(``[S Gamma_theta^T][F; lambda] = tau``).

Per leg type three functions are written: ``coefficients_<type>`` (the scalar coefficients K
from the inertial and geometric parameters and gravity), ``terms_<type>(K, ca, sa, cb, sb, dq,
..., ddphi3)`` (the state-dependent part, from the cosines and sines of the leg's two angles of
``LEG_ANGLES`` and the rates and accelerations; elementwise: the numpy path calls it on columns,
and :mod:`workbench.analysis.dynamics_kernels` compiles the very same function with numba and
calls it on floats, so both paths share one text of the formulas) and ``tau_<type>`` (the numpy
entry point, (N, 3) in and out).

Regenerate with::

    .venv/bin/python -m workbench.analysis.lagrange_derivation          # writes the module
    .venv/bin/python -m workbench.analysis.lagrange_derivation --check  # exit 1 if it differs
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

GENERATED = Path(__file__).with_name("lagrange_generated.py")

#: the bodies of each leg type (leg-local roles), as in workbench.robots.legs
LEG_BODIES = {
    "PRPaR": ("slider", "proximal", "bar1", "bar2", "distal"),
    "PRRR": ("slider", "link3", "link4"),
}
#: geometry parameters of each leg type
LEG_GEOMETRY = {
    "PRPaR": ("l4", "l7", "r", "w"),
    "PRRR": ("l3", "l4", "l7", "r", "y0", "z0"),
}
INERTIA_PARAMS = ("m", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
#: the two angles whose cosines and sines are all the terms need: (ca, sa, cb, sb) arguments
LEG_ANGLES = {
    "PRPaR": ("phi2", "phi3"),
    "PRRR": ("phi2", "phi2 + phi3"),
}


def _rot(axis, a):
    import sympy as sp

    c, s = sp.cos(a), sp.sin(a)
    if axis == "x":
        return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def leg_kinematics(leg_type: str):
    """Symbolic body frames of one leg in leg coordinates.

    Returns
    -------
    coords : list of sympy.Symbol
        ``q, phi2, phi3``.
    geometry : dict of str to Symbol
    frames : dict of str to (R (3x3 Matrix), origin (3x1 Matrix))
    P : Matrix
        The platform point ``P_i(theta_i)``.
    """
    import sympy as sp

    q, phi2, phi3 = sp.symbols("q phi2 phi3", real=True)
    geo = {k: sp.Symbol(k, real=True) for k in LEG_GEOMETRY[leg_type]}
    e, f = sp.Matrix([1, 0, 0]), sp.Matrix([0, 1, 0])
    I3 = sp.eye(3)
    if leg_type == "PRPaR":
        l4, l7, r, w = (geo[k] for k in ("l4", "l7", "r", "w"))
        B = (q - l7 + r) * e
        u = sp.Matrix([sp.cos(phi3) * sp.cos(phi2), sp.sin(phi3), -sp.cos(phi3) * sp.sin(phi2)])
        P = (q - l7) * e - l4 * u
        C = P + r * e
        Ry = _rot("y", phi2)
        Rbar = Ry * _rot("z", phi3)
        frames = {"slider": (I3, B), "proximal": (Ry, B), "bar1": (Rbar, C + w / 2 * f),
                  "bar2": (Rbar, C - w / 2 * f), "distal": (Ry, C)}
    elif leg_type == "PRRR":
        l3, l4, l7, r, y0, z0 = (geo[k] for k in ("l3", "l4", "l7", "r", "y0", "z0"))
        B = sp.Matrix([q - l7 + r, y0, z0])
        K = B + l3 * sp.Matrix([0, sp.cos(phi2), sp.sin(phi2)])
        P = sp.Matrix([q - l7, y0 + l3 * sp.cos(phi2) + l4 * sp.cos(phi2 + phi3),
                       z0 + l3 * sp.sin(phi2) + l4 * sp.sin(phi2 + phi3)])
        frames = {"slider": (I3, B), "link3": (_rot("x", phi2), B),
                  "link4": (_rot("x", phi2 + phi3), K)}
    else:
        raise KeyError(leg_type)
    return [q, phi2, phi3], geo, frames, P


def _pythagoras(expr, coords):
    """``expr`` expanded with every ``sin(a)**2`` of the leg's angles (``phi2``, ``phi3``,
    ``phi2 + phi3``) written ``1 - cos(a)**2``: like terms then cancel (about a third fewer
    state monomials), the same function."""
    import sympy as sp

    q, phi2, phi3 = coords
    for a in (phi2, phi3, phi2 + phi3):
        expr = sp.expand(expr.subs(sp.sin(a) ** 2, 1 - sp.cos(a) ** 2))
    return expr


def derive(leg_type: str):
    """Euler-Lagrange expressions of one leg type.

    Returns
    -------
    tau : list of 3 sympy expressions
    inputs : dict
        ``coords, rates, accels`` (lists of Symbols), ``geometry`` (dict), ``bodies``
        (role -> dict of inertia Symbols), ``mP``, ``gamma`` (3 Symbols).
    """
    import sympy as sp

    coords, geo, frames, P = leg_kinematics(leg_type)
    rates = list(sp.symbols("dq dphi2 dphi3", real=True))
    accels = list(sp.symbols("ddq ddphi2 ddphi3", real=True))
    gamma = sp.Matrix(sp.symbols("gx gy gz", real=True))
    mP = sp.Symbol("mP", real=True)
    bodies = {}

    def ddt(expr):
        return sum(sp.diff(expr, c) * r for c, r in zip(coords, rates))

    T = 0
    V = 0
    for role, (R, o) in frames.items():
        par = {k: sp.Symbol(f"{role}_{k}", real=True) for k in INERTIA_PARAMS}
        bodies[role] = par
        m = par["m"]
        com = sp.Matrix([par["cx"], par["cy"], par["cz"]])
        I = sp.Matrix([[par["Ixx"], par["Ixy"], par["Ixz"]],
                       [par["Ixy"], par["Iyy"], par["Iyz"]],
                       [par["Ixz"], par["Iyz"], par["Izz"]]])
        c = o + R * com
        vc = c.applyfunc(ddt)
        W = (R.T * R.applyfunc(ddt)).applyfunc(sp.simplify)      # skew(w_body)
        wb = sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])
        T += sp.Rational(1, 2) * m * (vc.T * vc)[0] + sp.Rational(1, 2) * (wb.T * I * wb)[0]
        V += m * (gamma.T * c)[0]
    vP = P.applyfunc(ddt)
    T += sp.Rational(1, 2) * mP * (vP.T * vP)[0]
    V += mP * (gamma.T * P)[0]
    L = T - V
    tau = []
    for j in range(3):
        dL_dqd = sp.diff(L, rates[j])
        expr = (sum(sp.diff(dL_dqd, coords[k]) * rates[k] for k in range(3))
                + sum(sp.diff(dL_dqd, rates[k]) * accels[k] for k in range(3))
                - sp.diff(L, coords[j]))
        tau.append(_pythagoras(sp.expand(expr), coords))
    return tau, {"coords": coords, "rates": rates, "accels": accels, "geometry": geo,
                 "bodies": bodies, "mP": mP, "gamma": list(gamma)}


def _function_source(leg_type: str) -> str:
    import sympy as sp
    from sympy.printing.numpy import NumPyPrinter

    tau, inp = derive(leg_type)
    # group the expanded terms by their state-dependent factor: tau_j = sum_k K_jk(params) *
    # m_jk(theta, thetadot, thetaddot). The coefficients K_jk (combinations of the inertial and
    # geometric parameters, like the base parameters of a regressor form) are scalars computed
    # once per call; only the monomials m_jk cost array operations (about 3x fewer than the
    # expanded sum).
    state = set(inp["coords"] + inp["rates"] + inp["accels"])
    coefficients = []
    grouped = []
    for j, expr in enumerate(tau):
        by_state: dict = {}
        for term in sp.Add.make_args(expr):
            s_part, p_part = [], []
            for factor in sp.Mul.make_args(term):
                (s_part if factor.free_symbols & state else p_part).append(factor)
            key = sp.Mul(*s_part)
            by_state[key] = by_state.get(key, 0) + sp.Mul(*p_part)
        terms = []
        for k, (mono, coef) in enumerate(by_state.items()):
            c = sp.Symbol(f"K{j}_{k}")
            coefficients.append((c, coef))
            terms.append(c * mono)
        grouped.append(sp.Add(*terms))
    # the angles enter through the cosines and sines of two of them only: those become the
    # arguments (ca, sa, cb, sb), computed once per sample by the caller (the kernels share them
    # with the leg Jacobian)
    q, phi2, phi3 = inp["coords"]
    trig = {}
    for k, text in zip("ab", LEG_ANGLES[leg_type]):
        angle = sp.sympify(text, locals={"phi2": phi2, "phi3": phi3})
        trig[sp.cos(angle)] = sp.Symbol(f"c{k}", real=True)
        trig[sp.sin(angle)] = sp.Symbol(f"s{k}", real=True)
    grouped = [g.xreplace(trig) for g in grouped]
    left = set().union(*(g.free_symbols for g in grouped)) & {q, phi2, phi3}
    if left:
        raise ValueError(f"{leg_type}: terms still depend on {sorted(map(str, left))} beyond "
                         f"the cosines and sines of {LEG_ANGLES[leg_type]}")
    repl, reduced = sp.cse(grouped, symbols=sp.numbered_symbols("x"), optimizations="basic")
    printer = NumPyPrinter({"fully_qualified_modules": True})
    name = f"tau_{leg_type}"
    roles = LEG_BODIES[leg_type]
    ksyms = [sym for sym, _ in coefficients]
    state_args = "ca, sa, cb, sb, dq, dphi2, dphi3, ddq, ddphi2, ddphi3"
    a_text, b_text = (t.replace("phi2", "th[:, 1]").replace("phi3", "th[:, 2]")
                      for t in LEG_ANGLES[leg_type])
    # 1. the coefficients K (scalars, once per robot and gravity)
    lines = [
        f"def coefficients_{leg_type}(geometry, bodies, mP, gamma):",
        f'    """The {len(ksyms)} parameter combinations K of a {leg_type} leg, shape '
        f'({len(ksyms)},) (generated).',
        "",
        f"    Arguments as :func:`{name}`; ``K`` is the first argument of "
        f":func:`terms_{leg_type}`.",
        '    """',
        f"    {', '.join(LEG_GEOMETRY[leg_type])}, = "
        f"({', '.join(f'geometry[{k!r}]' for k in LEG_GEOMETRY[leg_type])},)",
        "    gx, gy, gz = gamma",
    ]
    for role in roles:
        names = [f"{role}_{k}" for k in INERTIA_PARAMS]
        lines.append(f"    {', '.join(names)} = (")
        lines.append(f"        bodies[{role!r}][k] for k in {INERTIA_PARAMS!r})")
    for sym, expr in coefficients:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    lines.append("    return numpy.array([")
    for k0 in range(0, len(ksyms), 8):
        lines.append("        " + ", ".join(str(s) for s in ksyms[k0:k0 + 8]) + ",")
    lines.append("    ], dtype=float)")
    lines += ["", ""]
    # 2. the state-dependent terms: elementwise, so the same code runs on numpy arrays (N,) and,
    # compiled by numba, on floats (workbench.analysis.dynamics_kernels)
    lines += [
        f"def terms_{leg_type}(K, {state_args}):",
        f'    """``(tau_q, tau_phi2, tau_phi3)`` of a {leg_type} leg from its coefficients K '
        f'(generated).',
        "",
        f"    ``ca, sa, cb, sb``: cos and sin of a = {LEG_ANGLES[leg_type][0]} and "
        f"b = {LEG_ANGLES[leg_type][1]}; then the",
        "    rates and accelerations of (q, phi2, phi3). Elementwise: arrays of one shape, or",
        "    floats (the numba kernels compile this function).",
        '    """',
    ]
    for k0 in range(0, len(ksyms), 8):
        chunk = ksyms[k0:k0 + 8]
        lines.append(f"    {', '.join(str(s) for s in chunk)}, = ("
                     + ", ".join(f"K[{k0 + j}]" for j in range(len(chunk))) + ",)")
    for sym, expr in repl:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    outs = []
    for j, expr in enumerate(reduced):
        lines.append(f"    tau{j} = {printer.doprint(expr)}")
        outs.append(f"tau{j}")
    lines.append(f"    return {', '.join(outs)}")
    lines += ["", ""]
    # 3. the numpy entry point
    lines += [
        f"def {name}(th, dth, ddth, geometry, bodies, mP, gamma):",
        f'    """Euler-Lagrange terms of a {leg_type} leg (generated; see lagrange_derivation).',
        "",
        "    Parameters",
        "    ----------",
        "    th, dth, ddth : ndarray, shape (N, 3)",
        "        Leg coordinates (q, phi2, phi3) and their first and second time derivatives.",
        f"    geometry : dict  ({', '.join(LEG_GEOMETRY[leg_type])})",
        f"    bodies : dict of role ({', '.join(roles)}) to dict of "
        f"({', '.join(INERTIA_PARAMS)}) in body axes",
        "    mP : float",
        "        Translating mass at the platform point (platform + payload on the platform leg).",
        "    gamma : array-like, shape (3,)",
        "        Gravity vector g E^T e_z in leg axes.",
        "",
        "    Returns",
        "    -------",
        "    tau : ndarray, shape (N, 3)",
        '    """',
        f"    K = coefficients_{leg_type}(geometry, bodies, mP, gamma)",
        f"    a, b = {a_text}, {b_text}",
        f"    tau = terms_{leg_type}(K, numpy.cos(a), numpy.sin(a), numpy.cos(b), numpy.sin(b),",
        "                         dth[:, 0], dth[:, 1], dth[:, 2], ddth[:, 0], ddth[:, 1], "
        "ddth[:, 2])",
        "    n = len(th)",
        "    return numpy.stack([numpy.broadcast_to(numpy.asarray(t, dtype=float), (n,)) "
        "for t in tau], -1)",
    ]
    return "\n".join(lines) + "\n"


def generate_source() -> str:
    """The full text of :mod:`workbench.analysis.lagrange_generated`."""
    import sympy as sp

    head = [
        '"""Generated by workbench.analysis.lagrange_derivation (sympy '
        f'{sp.__version__}); do not edit.',
        "",
        "Euler-Lagrange terms d/dt dL/dthetadot - dL/dtheta of each leg type, from the symbolic",
        "Lagrangian L = T - V of its bodies (see the derivation module's docstring).",
        '"""',
        "",
        "import numpy",
        "",
        f"LEG_BODIES = {LEG_BODIES!r}",
        f"LEG_GEOMETRY = {LEG_GEOMETRY!r}",
        f"INERTIA_PARAMS = {INERTIA_PARAMS!r}",
        f"LEG_ANGLES = {LEG_ANGLES!r}",
        "",
        "",
    ]
    body = ["\n\n".join(_function_source(t) for t in LEG_BODIES)]
    tail = ["", "", "FUNCTIONS = {" + ", ".join(f"{t!r}: tau_{t}" for t in LEG_BODIES) + "}",
            "COEFFICIENTS = {" + ", ".join(f"{t!r}: coefficients_{t}" for t in LEG_BODIES) + "}",
            "TERMS = {" + ", ".join(f"{t!r}: terms_{t}" for t in LEG_BODIES) + "}", ""]
    return "\n".join(head) + "\n" + "\n".join(body) + "\n".join(tail)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="derive the Lagrange terms and write "
                                             f"{GENERATED.name}")
    ap.add_argument("--check", action="store_true",
                    help="do not write; exit 1 if the committed file differs")
    ap.add_argument("--output", type=Path, default=GENERATED)
    args = ap.parse_args(argv)
    src = generate_source()
    if args.check:
        same = args.output.is_file() and args.output.read_text() == src
        print(f"{args.output}: {'up to date' if same else 'differs from the derivation'}")
        return 0 if same else 1
    args.output.write_text(src)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
