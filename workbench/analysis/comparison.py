"""Comparison of robots along the same trajectory, and the paper's two qualitative claims.

The reference paper (Simulation Results) states, from its Fig. 10-15:

(a) "for the same desired displacement of the end-effector for both parallel robots, the required
    displacements in motor joints in case of the coupled motions (for Orthoglide and for q2 and q3
    from 1PRRR+2PRPaR) are bigger";
(b) "for the parallel robot with one uncoupled motion ... the forces developed in the
    translational joints is sensitive bigger comparative with the parallel robot with 3 coupled
    motions", with "a total mass equivalent ... for both parallel robots".

:func:`compare` evaluates both on our numbers. Actuator ``q_i`` is taken to drive the platform
axis ``i`` (x, y, z), as for both robots of the paper; an actuator is *decoupled* when
``q_i - x_i`` stays constant along the trajectory (``q1 = x + l7a``, eq. 2).
"""

from __future__ import annotations

import numpy as np

AXES = ("x", "y", "z")
ACTUATORS = ("q1", "q2", "q3")
#: the quantities of the table: key, unit, label
QUANTITIES = (("peak_force", "N", "peak |F|"), ("rms_force", "N", "RMS F"),
              ("peak_power", "W", "peak |F qdot|"), ("energy_abs", "J", "energy (integral of |P|)"),
              ("energy", "J", "net work"))
#: relative tolerance for "equal"
EQUAL_RTOL = 1e-9


def _trapz_abs(y, t):
    s = np.abs(y)
    return 0.5 * np.sum((s[1:] + s[:-1]) * np.diff(t)[:, None], axis=0)


def motion_coupling(trajectory) -> dict:
    """Per axis: platform and actuator displacement, travel, peak rates and whether coupled.

    Parameters
    ----------
    trajectory : TrajectoryResult

    Returns
    -------
    dict
        axis -> {"actuator", "coupled", "platform_range", "actuator_range", "range_ratio",
        "platform_net", "actuator_net", "platform_travel", "actuator_travel", "travel_ratio",
        "platform_peak_speed", "actuator_peak_speed", "speed_ratio", "actuator_monotonic",
        "max_lead", "offset_at_start"} (``max_lead``: largest
        ``|(q_i - q_i(0)) - (x_i - x_i(0))|``, m; ``offset_at_start``: ``q_i(0) - x_i(0)``, m).
    """
    tr = trajectory
    x, q, v, qd, t = tr.x, tr.q, tr.v, tr.qd, tr.t
    travel_x, travel_q = _trapz_abs(v, t), _trapz_abs(qd, t)
    out = {}
    for i, (ax, act) in enumerate(zip(AXES, ACTUATORS)):
        rel = q[:, i] - x[:, i]
        scale = max(float(np.ptp(x[:, i])), 1e-12)
        coupled = bool(np.ptp(rel) > 1e-9 * max(scale, 1e-3))
        pr, ar = float(np.ptp(x[:, i])), float(np.ptp(q[:, i]))
        dq = np.diff(q[:, i])
        out[ax] = {
            "actuator": act,
            "coupled": coupled,
            "platform_range": pr,
            "actuator_range": ar,
            "range_ratio": ar / pr if pr > 0 else float("nan"),
            "platform_net": float(x[-1, i] - x[0, i]),
            "actuator_net": float(q[-1, i] - q[0, i]),
            "platform_travel": float(travel_x[i]),
            "actuator_travel": float(travel_q[i]),
            "travel_ratio": float(travel_q[i] / travel_x[i]) if travel_x[i] > 0 else float("nan"),
            "platform_peak_speed": float(np.abs(v[:, i]).max()),
            "actuator_peak_speed": float(np.abs(qd[:, i]).max()),
            "speed_ratio": (float(np.abs(qd[:, i]).max() / np.abs(v[:, i]).max())
                            if np.abs(v[:, i]).max() > 0 else float("nan")),
            "actuator_monotonic": bool(np.all(dq >= -1e-15) or np.all(dq <= 1e-15)),
            "max_lead": float(np.abs((q[:, i] - q[0, i]) - (x[:, i] - x[0, i])).max()),
            "offset_at_start": float(q[0, i] - x[0, i]),
        }
    return out


def _claim_a(keys, names, coupling) -> dict:
    evidence = {k: coupling[k] for k in keys}
    bigger, equal_dec, notes = [], [], []
    for k in keys:
        for ax, c in coupling[k].items():
            if c["coupled"]:
                bigger.append(c["actuator_range"] > c["platform_range"] * (1 + EQUAL_RTOL))
            else:
                equal_dec.append(abs(c["actuator_range"] - c["platform_range"])
                                 <= EQUAL_RTOL * max(c["platform_range"], 1e-12))
    holds = bool(bigger) and all(bigger) and all(equal_dec)
    coupled = [(k, ax, c) for k in keys for ax, c in coupling[k].items() if c["coupled"]]
    decoupled = [f"{names[k]} {c['actuator']}" for k in keys for ax, c in coupling[k].items()
                 if not c["coupled"]]
    rr = [c["range_ratio"] for _, _, c in coupled]
    sr = [c["speed_ratio"] for _, _, c in coupled]
    ld = [c["max_lead"] for _, _, c in coupled]
    if decoupled:
        notes.append(f"The decoupled actuator ({', '.join(decoupled)}) moves exactly as the "
                     f"platform (q1 = x + l7a, eq. 2).")
    if holds:
        notes.append(f"Every coupled actuator's displacement exceeds the platform's along its axis "
                     f"(ratios {min(rr):.4f} to {max(rr):.4f}).")
    else:
        same = all(abs(r - 1) <= 1e-6 for r in rr)
        mono = all(c["actuator_monotonic"] for _, _, c in coupled)
        if same:
            notes.append(
                "On this trajectory the coupled actuators move exactly as far as the platform "
                f"(displacement ratios {min(rr):.6f} to {max(rr):.6f}): q_i = x_i + "
                "sqrt(l4^2 - x_j^2 - x_k^2) + l7 (eq. 3) and x_j^2 + x_k^2 is the same at both end "
                "points (here they are symmetric about the isotropic point), so the coupling term "
                "has the same value at both ends"
                + (" and q_i is monotonic" if mono else "") + ". The coupling shows in the rates "
                f"instead: mid-path the coupled actuators run ahead of the platform by up to "
                f"{1e3 * min(ld):.1f} to {1e3 * max(ld):.1f} mm and their peak speed is {min(sr):.4f} "
                f"to {max(sr):.4f} times the platform's along the same axis.")
        else:
            notes.append(
                f"Some coupled actuators move less than the platform (ratios {min(rr):.4f} to "
                f"{max(rr):.4f}): the coupling term sqrt(l4^2 - x_j^2 - x_k^2) of eq. 3 can add to or "
                "subtract from x_i depending on where the path goes relative to the isotropic "
                "point, so 'bigger' is not a property of the architecture alone.")
        off = [c["offset_at_start"] for _, _, c in coupled]
        notes.append("The paper's Fig. 10-12 draw q_i and x_i on the same axes; q_i carries the "
                     f"offset sqrt(l4^2 - ...) + l7 ({min(off):.3f} to {max(off):.3f} m here at the "
                     "start), which makes q_i look 'bigger' without the actuator moving more.")
    return {
        "claim": "(a) for the same platform displacement the coupled actuators move more than the "
                 "platform (the decoupled one moves the same)",
        "holds": holds,
        "evidence": evidence,
        "explanation": " ".join(notes),
        "figures": ["fig10_displacement_x", "fig11_displacement_y", "fig12_displacement_z"],
    }


def leg_weight_share(robot, P, gravity: float = 9.81) -> dict:
    """Where the weight of each leg's links goes, at rest at the pose ``P``.

    For each leg, the actuator forces due to the gravity of that leg's bodies other than the
    slider (the slider's weight rests on its guide), divided by ``g``: the mass each actuator
    carries for that leg, kg.

    Parameters
    ----------
    robot : ParallelRobot
    P : array-like, shape (3,)

    Returns
    -------
    dict
        leg label -> {"links_mass": kg, "on_actuators": [kg on q1, q2, q3]}.
    """
    import copy
    from dataclasses import replace

    from workbench.analysis.dynamics import inverse_dynamics_cartesian

    P = np.asarray(P, dtype=float).reshape(1, 3)
    zero = np.zeros((1, 3))
    out = {}
    for leg in robot.legs:
        links = [n for n in leg.body_names if not n.startswith("slider")]
        rc = copy.copy(robot)
        rc.bodies = {n: (b if n in links else replace(b, mass=0.0, inertia=np.zeros((3, 3))))
                     for n, b in robot.bodies.items()}
        F, _, ok = inverse_dynamics_cartesian(rc, P, zero, zero, gravity=gravity)
        out[leg.label] = {"links_mass": float(sum(robot.bodies[n].mass for n in links)),
                          "on_actuators": [float(x) for x in F[0] / gravity] if ok[0] else None}
    return out


def _claim_b(keys, names, dyn_scalars, coupling, start_forces, shares=None) -> dict:
    ncoupled = {k: sum(c["coupled"] for c in coupling[k].values()) for k in keys}
    masses = {k: dyn_scalars[k]["total_moving_mass"] for k in keys}
    dec = [k for k in keys if ncoupled[k] < 3]
    full = [k for k in keys if ncoupled[k] == 3]
    evidence = {
        "leg_weight_share_at_start": shares or {},
        "coupled_axes": ncoupled,
        "total_moving_mass": masses,
        "peak_force": {k: dyn_scalars[k]["peak_force"] for k in keys},
        "rms_force": {k: dyn_scalars[k]["rms_force"] for k in keys},
        "force_at_rest_start": start_forces,
    }
    if not dec or not full:
        return {"claim": "(b) with the same total moving mass the robot with one decoupled motion "
                         "needs larger driving forces",
                "holds": False, "evidence": evidence,
                "explanation": "needs one robot with three coupled motions and one with a decoupled "
                               "motion; not evaluated",
                "figures": ["fig13_force_q1", "fig14_force_q2", "fig15_force_q3"]}
    d, f = dec[0], full[0]
    same_mass = abs(masses[d] - masses[f]) <= EQUAL_RTOL * max(masses[d], masses[f])
    pk_d, pk_f = dyn_scalars[d]["peak_force"], dyn_scalars[f]["peak_force"]
    rm_d, rm_f = dyn_scalars[d]["rms_force"], dyn_scalars[f]["rms_force"]
    peak_larger = {a: pk_d[a] > pk_f[a] for a in ACTUATORS}
    rms_larger = {a: rm_d[a] > rm_f[a] for a in ACTUATORS}
    holds = bool(same_mass and all(peak_larger.values()))
    ratios = {a: pk_d[a] / pk_f[a] for a in ACTUATORS}
    evidence.update({"peak_ratio": ratios, "peak_larger": peak_larger, "rms_larger": rms_larger,
                     "rms_ratio": {a: rm_d[a] / rm_f[a] for a in ACTUATORS}})
    notes = []
    if not same_mass:
        notes.append(f"The total moving masses differ ({masses[d]:.3f} vs {masses[f]:.3f} kg), so "
                     "the comparison is not the paper's equal-mass one.")
    rr = ", ".join(f"{a} {ratios[a]:.3f}" for a in ACTUATORS)
    notes.append(f"Peak |F| of {names[d]} over {names[f]}: {rr}.")
    if holds:
        notes.append("With the same total moving mass the robot with one decoupled motion needs "
                     "larger peak driving forces on every actuator, as the paper states.")
    else:
        smaller = [a for a in ACTUATORS if not peak_larger[a]]
        notes.append(f"The claim fails for {', '.join(smaller)}: equal total mass does not fix how "
                     "the mass is distributed over the legs, which sets the forces.")
    rl = [a for a in ACTUATORS if rms_larger[a]]
    if len(rl) < 3:
        notes.append(f"In RMS terms {names[d]} needs more only on {', '.join(rl) or 'none'}: the "
                     "peaks, not the average effort, carry the difference.")
    sd, sf = start_forces.get(d), start_forces.get(f)
    if sd is not None and sf is not None:
        share = ""
        if shares and d in shares and f in shares:
            dec_axes = [i for i, c in enumerate(coupling[d].values()) if not c["coupled"]]
            lab = "abc"[dec_axes[0]] if dec_axes else "a"
            sd_, sf_ = shares[d].get(lab), shares[f].get(lab)
            if sd_ and sf_ and sd_["on_actuators"] and sf_["on_actuators"]:
                share = (f" Computed at the start pose: of the {sd_['links_mass']:.2f} kg of links of "
                         f"leg {lab}, {sd_['on_actuators'][2]:.3f} kg rests on q3 in {names[d]} "
                         f"against {sf_['on_actuators'][2]:.3f} kg of {sf_['links_mass']:.2f} kg in "
                         f"{names[f]}.")
        notes.append(f"The vertical actuator q3 dominates through gravity: at rest at the start "
                     f"F_q3 = {sd[2]:.2f} N ({names[d]}) vs {sf[2]:.2f} N ({names[f]}). In the "
                     "PRRR leg the three revolute axes are parallel to x: the moments of its links' weight "
                     "about those axes can only be balanced through the platform, so most of that "
                     "weight reaches the parallelogram legs b and c (q3 mostly, q2 through the "
                     "inclination of leg b), whereas a parallelogram bar of leg a, with a two-axis "
                     "joint at each end, puts about half of its weight on the slider's guide."
                     + share)
    return {
        "claim": "(b) with the same total moving mass the robot with one decoupled motion needs "
                 "larger driving forces",
        "holds": holds,
        "evidence": evidence,
        "explanation": " ".join(notes),
        "figures": ["fig13_force_q1", "fig14_force_q2", "fig15_force_q3"],
    }


def compare(results: dict, robots: dict | None = None) -> dict:
    """Compare robots along the same trajectory.

    Parameters
    ----------
    results : dict
        ``robot_key -> {"trajectory": TrajectoryResult, "dynamics": DynamicsResult}``, in
        display order.
    robots : dict, optional
        ``robot_key -> ParallelRobot``; when given, claim (b) also reports where the weight of
        each leg's links goes at the start pose (:func:`leg_weight_share`).

    Returns
    -------
    dict
        JSON-serialisable:

        ``robots``: the keys; ``names``: display names;
        ``table``: list of rows ``{"quantity", "unit", "label", "actuator", "values":
        {key: value}, "larger": key needing more (by magnitude), "ratio": larger / smaller}``;
        ``totals``: per quantity, the sum over actuators per robot and which robot needs more;
        ``coupling``: :func:`motion_coupling` per robot;
        ``claims``: ``{"a": {...}, "b": {...}}``, each ``{"claim", "holds", "evidence",
        "explanation", "figures"}`` (``figures``: the names used by
        :mod:`workbench.reporting.figures_dynamics`).
    """
    keys = list(results)
    names = {}
    dyn_scalars, coupling, start_forces = {}, {}, {}
    for k in keys:
        tr, dyn = results[k]["trajectory"], results[k]["dynamics"]
        names[k] = dyn.robot_name or tr.robot_name or k
        dyn_scalars[k] = dyn.scalars()
        coupling[k] = motion_coupling(tr)
        if np.allclose(tr.v[0], 0.0, atol=1e-15) and np.allclose(tr.a[0], 0.0, atol=1e-15):
            start_forces[k] = [float(x) for x in dyn.F[0]]
    shares = None
    if robots:
        shares = {k: leg_weight_share(robots[k], results[k]["trajectory"].x[0])
                  for k in keys if k in robots}
    table = []
    totals = {}
    for qty, unit, label in QUANTITIES:
        for a in ACTUATORS:
            vals = {k: dyn_scalars[k][qty][a] for k in keys}
            mag = {k: abs(v) for k, v in vals.items()}
            big = max(mag, key=mag.get)
            small = min(mag.values())
            table.append({"quantity": qty, "unit": unit, "label": label, "actuator": a,
                          "values": vals, "larger": big,
                          "ratio": float(mag[big] / small) if small > 0 else float("inf")})
        tot = {k: float(sum(abs(dyn_scalars[k][qty][a]) for a in ACTUATORS)) for k in keys}
        totals[qty] = {"unit": unit, "values": tot, "larger": max(tot, key=tot.get)}
    return {
        "robots": keys,
        "names": names,
        "table": table,
        "totals": totals,
        "coupling": coupling,
        "claims": {"a": _claim_a(keys, names, coupling),
                   "b": _claim_b(keys, names, dyn_scalars, coupling, start_forces, shares)},
    }


__all__ = ["compare", "motion_coupling", "leg_weight_share", "QUANTITIES"]
