"""Sagittal models of a person from an anthropometric table (de Leva 1996).

Source of the table: P. de Leva, "Adjustments to Zatsiorsky-Seluyanov's segment
inertia parameters", Journal of Biomechanics 29(9):1223-1230, 1996 (Table 4:
segment mass in % of body mass, CoM position and sagittal radius of gyration in
% of the segment length, for young adult males and females; Table 1: mean
segment lengths of the sample, stature 1741 mm (M) and 1735 mm (F)). The
numbers below are copied from those tables; lengths are scaled to the person's
height by ``height / stature``.

Not in de Leva's table, so taken from D. A. Winter, Biomechanics and Motor
Control of Human Movement (4th ed., 2009, Fig. 4.1): the ankle height 0.039 H
and the foot length 0.152 H. Assumed here: the ankle lies above the point
``ankle_from_heel`` (default 0.25) of the foot length from the heel.

Models (links from the ankle up; the two legs, and the two arms, are lumped side by side: their
masses and their inertias about their own CoMs double, their lengths and CoM positions do not):

* 2 segments: legs (shanks + thighs, ankle to hip joint), HAT (trunk, head, arms; hip to vertex);
* 3 segments: shanks (ankle to knee), thighs (knee to hip), HAT;
* 4 segments: shanks, thighs, trunk with the arms (hip to cervicale), head (cervicale to vertex).

The table gives each CoM from the segment's first endpoint (head from the vertex, trunk from the
cervicale, limbs from their proximal joint), which is the upper one in upright stance; a link's CoM
from its lower joint is therefore ``(1 - c) L``. The arms hang along the trunk from the cervicale
height (the shoulder joint centre is put there: an approximation of a few cm), their CoMs ``c L``
below their proximal joints. Each segment's CoM lies on the line of its joints (the table gives
the CoM along the segment only); the inertia about the CoM is ``m (r_sag L)^2``; composites (legs,
HAT, trunk with arms) use the parallel-axis theorem in the upright pose. The feet are fixed to
the ground and are not links of the model (their mass, 2 x 1.37 % (M), is reported in ``source``).
"""

from __future__ import annotations

import math

from balance_opt.errors import RobotError
from balance_opt.robot.model import LinearConstraint, Link, Robot

__all__ = ["DE_LEVA_1996", "STATURE_MM", "human"]

# segment: (endpoints, length [mm] F, M, mass [% body] F, M, CoM [% length from the first endpoint] F, M,
#           sagittal radius of gyration [% length] F, M)        de Leva (1996), Tables 1 and 4
DE_LEVA_1996 = {
    "head":      ("VERT-CERV", (243.7, 242.9), (6.68, 6.94), (48.41, 50.02), (27.1, 30.3)),
    "trunk":     ("CERV-MIDH", (614.8, 603.3), (42.57, 43.46), (49.64, 51.38), (30.7, 32.8)),
    "upper_arm": ("SJC-EJC", (275.1, 281.7), (2.55, 2.71), (57.54, 57.72), (27.8, 28.5)),
    "forearm":   ("EJC-WJC", (264.3, 268.9), (1.38, 1.62), (45.59, 45.74), (26.1, 27.6)),
    "hand":      ("WJC-MET3", (78.0, 86.2), (0.56, 0.61), (74.74, 79.00), (53.1, 62.8)),
    "thigh":     ("HJC-KJC", (368.5, 422.2), (14.78, 14.16), (36.12, 40.95), (36.9, 32.9)),
    "shank":     ("KJC-LMAL", (432.3, 434.0), (4.81, 4.33), (44.16, 44.59), (27.1, 25.5)),
    "foot":      ("HEEL-TTIP", (228.3, 258.1), (1.29, 1.37), (40.14, 44.15), (29.9, 25.7)),
}
STATURE_MM = (1735.0, 1741.0)  # the samples' mean statures, F and M
WINTER_ANKLE_HEIGHT = 0.039  # of the height
WINTER_FOOT_LENGTH = 0.152  # of the height


def _segment(name: str, sex: int, mass: float, scale: float) -> tuple[float, float, float, float]:
    """One segment of the table for this person.

    Parameters
    ----------
    name : str
        A key of ``DE_LEVA_1996``.
    sex : int
        The table's column: 0 female, 1 male.
    mass : float
        Body mass [kg].
    scale : float
        Table length [mm] to this person's length [m].

    Returns
    -------
    tuple of float
        Mass [kg], length [m], CoM distance from the segment's first endpoint in the table [m],
        moment of inertia about the segment's CoM in the sagittal plane [kg m^2].
    """
    _, L, m, c, r = DE_LEVA_1996[name]
    length = L[sex] * scale
    seg_mass = m[sex] / 100.0 * mass
    return seg_mass, length, c[sex] / 100.0 * length, seg_mass * (r[sex] / 100.0 * length) ** 2


def _pair(part: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """Both legs or both arms side by side: mass and inertia double, length and CoM position do not."""
    m, length, c, J = part
    return 2.0 * m, length, c, 2.0 * J


def _composite(parts: list[tuple[float, float, float]]) -> tuple[float, float, float]:
    """Bodies stacked upright on one line, lumped into one.

    Parameters
    ----------
    parts : list of (float, float, float)
        Each body's mass [kg], CoM height above the lumped link's lower joint [m] and moment of
        inertia about its own CoM [kg m^2].

    Returns
    -------
    tuple of float
        Total mass [kg], CoM height above the lower joint [m], moment of inertia about that CoM
        [kg m^2] (parallel-axis theorem).
    """
    m = sum(p[0] for p in parts)
    y = sum(p[0] * p[1] for p in parts) / m
    J = sum(p[2] + p[0] * (p[1] - y) ** 2 for p in parts)
    return m, y, J


def human(mass: float = 75.0, height: float = 1.78, sex: str = "male", segments: int = 3, *,
          ankle_from_heel: float = 0.25, rot_margin: float = 0.02, name: str | None = None) -> Robot:
    """A person as an n-link sagittal chain from de Leva (1996) (see the module docstring).

    Parameters
    ----------
    mass : float
        Body mass [kg], including the feet (which are not links: ``source["feet_mass"]``).
    height : float
        Stature [m]; the table's lengths are scaled by ``height`` / the sample's mean stature.
    sex : {"male", "female"}
        The column of the table.
    segments : {2, 3, 4}
        2: legs (ankle to hip), HAT; 3: shanks, thighs, HAT; 4: shanks, thighs, trunk with the
        arms (hip to cervicale), head (cervicale to vertex).
    ankle_from_heel : float
        Where the ankle lies along the foot, as a fraction of the foot length from the heel.
    rot_margin : float
        The Region of Trust is the foot shrunk by this at each end [m].
    name : str, optional
        The robot's name; by default it says sex, mass, height and segments.

    Returns
    -------
    Robot
        Links from the ankle up. Signs s = (+1, -1, +1, +1) as the paper's Atlas: theta_1 > 0
        leans the shanks forward, theta_2 > 0 flexes the knee, theta_3 > 0 flexes the hip
        (leans the trunk forward), theta_4 > 0 bends the head forward; the 2-segment model has
        s = (+1, +1) (theta_2 > 0 flexes the hip).
    """
    if sex not in ("male", "female"):
        raise RobotError(f"human: sex must be 'male' or 'female' (the two columns of de Leva's table), got {sex!r}")
    if segments not in (2, 3, 4):
        raise RobotError(f"human: segments must be 2, 3 or 4, got {segments!r}")
    if not (mass > 0 and 0.5 < height < 2.5):
        raise RobotError(f"human: mass must be > 0 kg and height between 0.5 and 2.5 m, got {mass}, {height}")
    s = 0 if sex == "female" else 1
    scale = height / STATURE_MM[s]  # mm in the table -> m for this person
    seg = {k: _segment(k, s, mass, scale) for k in DE_LEVA_1996}

    # Every segment's first endpoint is its upper one when standing, so the CoM from the lower joint
    # is (1 - c) L; e.g. the shank (KJC-LMAL, 44.59 % M / 44.16 % F from the knee) has its CoM at
    # 55.41 % (M) / 55.84 % (F) of its length above the ankle, the thigh at 59.05 % / 63.88 % above
    # the knee, the trunk at 48.62 % / 50.36 % above the mid-hip, the head at 49.98 % / 51.59 %
    # above the cervicale.
    def up(part: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        m, length, c, J = part
        return m, length, length - c, J

    shank, thigh = up(_pair(seg["shank"])), up(_pair(seg["thigh"]))
    trunk, head = up(seg["trunk"]), up(seg["head"])
    # The arms hang from the cervicale height (the shoulder joint centre is put there, see the module
    # docstring): each arm segment's CoM lies c below its proximal joint. As (mass, height above the
    # mid-hip, J about own CoM):
    arms = []
    y_joint = trunk[1]
    for k in ("upper_arm", "forearm", "hand"):
        m_k, L_k, c_k, J_k = _pair(seg[k])
        arms.append((m_k, y_joint - c_k, J_k))
        y_joint -= L_k
    trunk_arms = _composite([(trunk[0], trunk[2], trunk[3])] + arms)
    hat = _composite([(trunk[0], trunk[2], trunk[3]), (head[0], trunk[1] + head[2], head[3])] + arms)
    # rows: (name, mass [kg], length [m], CoM from the lower joint [m], J about the CoM [kg m^2])
    hat_row = ("HAT", hat[0], trunk[1] + head[1], hat[1], hat[2])
    if segments == 2:
        legs = _composite([(shank[0], shank[2], shank[3]), (thigh[0], shank[1] + thigh[2], thigh[3])])
        rows = [("legs", legs[0], shank[1] + thigh[1], legs[1], legs[2]), hat_row]
        signs: tuple[int, ...] = (1, 1)
    else:
        rows = [("shanks",) + shank, ("thighs",) + thigh]
        if segments == 3:
            rows.append(hat_row)
        else:
            rows.append(("trunk and arms", trunk_arms[0], trunk[1], trunk_arms[1], trunk_arms[2]))
            rows.append(("head",) + head)
        signs = (1, -1, 1, 1)[:segments]
    pi = math.pi
    limits = {"shanks": (-pi / 4, pi / 2), "thighs": (0.0, 0.8 * pi), "HAT": (-pi / 6, pi / 2),
              "trunk and arms": (-pi / 6, pi / 2), "head": (-pi / 4, pi / 4), "legs": (-pi / 4, pi / 2)}
    links = tuple(Link(mass=m, inertia=J, length=L, com=c, sign=sg, lower=limits[nm][0], upper=limits[nm][1], name=nm)
                  for (nm, m, L, c, J), sg in zip(rows, signs))
    foot_length = WINTER_FOOT_LENGTH * height
    heel, toe = -ankle_from_heel * foot_length, (1 - ankle_from_heel) * foot_length
    constraints = (LinearConstraint((1.0, -1.0, 1.0) + (0.0,) * (segments - 3), 0.0),) if segments >= 3 else ()
    feet_mass = 2 * seg["foot"][0]
    return Robot(
        links=links, foot=(round(heel, 6), round(toe, 6)),
        rot=(round(heel + rot_margin, 6), round(toe - rot_margin, 6)),
        constraints=constraints, name=name or f"human-{sex}-{mass:g}kg-{height:g}m-{segments}seg",
        source={
            "table": "de Leva (1996), J. Biomech. 29(9):1223-1230, Tables 1 and 4; ankle height and foot length: "
                     "Winter (2009), Fig. 4.1",
            "mass": float(mass), "height": float(height), "sex": sex, "segments": segments,
            "feet_mass": round(feet_mass, 9), "ankle_height": round(WINTER_ANKLE_HEIGHT * height, 6),
            "approximations": [
                "the feet are fixed to the ground and not modelled",
                "the arms hang from the cervicale height; every CoM is on its segment's joint line",
                f"the ankle is above {ankle_from_heel:g} of the foot length from the heel (an assumption)",
            ],
        },
    )
