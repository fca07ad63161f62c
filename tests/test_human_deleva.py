"""The person model against de Leva (1996), computed by hand here from the table typed anew.

Each segment's CoM is placed in the standing body (heights above the ankle joint, the chain
stacked shank, thigh, trunk, head; the arms hanging from the cervicale), then a link's mass, CoM
from its lower joint and inertia about its CoM are summed from the segments it holds, and the
whole body's CoM (without the feet) from all of them. The symbolic model of
``balance_opt.dynamics`` is a second route: its CoM, link CoMs and ankle inertia at the upright
pose must equal the same hand values.
"""

from __future__ import annotations

import numpy as np
import pytest

from balance_opt.dynamics.model import Model
from balance_opt.robot.human import human

# P. de Leva, "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters", J. Biomech.
# 29(9):1223-1230, 1996, Table 4 (segment mass [% body mass], CoM position [% segment length from
# the first-named endpoint], sagittal radius of gyration [% segment length]) and the mean segment
# lengths [mm] and statures of its sample. Typed here independently of balance_opt/robot/human.py.
#          segment: endpoints (first -> second)   length  mass    CoM     r_sag
TABLE = {
    "male": {
        "stature": 1741.0,
        "head":      ("VERT -> CERV",             242.9,  6.94,  50.02,  30.3),
        "trunk":     ("CERV -> MIDH",             603.3, 43.46,  51.38,  32.8),
        "upper_arm": ("SJC -> EJC",               281.7,  2.71,  57.72,  28.5),
        "forearm":   ("EJC -> WJC",               268.9,  1.62,  45.74,  27.6),
        "hand":      ("WJC -> MET3",               86.2,  0.61,  79.00,  62.8),
        "thigh":     ("HJC -> KJC",               422.2, 14.16,  40.95,  32.9),
        "shank":     ("KJC -> LMAL",              434.0,  4.33,  44.59,  25.5),
        "foot":      ("HEEL -> TTIP",             258.1,  1.37,  44.15,  25.7),
    },
    "female": {
        "stature": 1735.0,
        "head":      ("VERT -> CERV",             243.7,  6.68,  48.41,  27.1),
        "trunk":     ("CERV -> MIDH",             614.8, 42.57,  49.64,  30.7),
        "upper_arm": ("SJC -> EJC",               275.1,  2.55,  57.54,  27.8),
        "forearm":   ("EJC -> WJC",               264.3,  1.38,  45.59,  26.1),
        "hand":      ("WJC -> MET3",               78.0,  0.56,  74.74,  53.1),
        "thigh":     ("HJC -> KJC",               368.5, 14.78,  36.12,  36.9),
        "shank":     ("KJC -> LMAL",              432.3,  4.81,  44.16,  27.1),
        "foot":      ("HEEL -> TTIP",             228.3,  1.29,  40.14,  29.9),
    },
}
ANKLE_HEIGHT = 0.039  # of the stature, Winter (2009), Fig. 4.1 (the model's ground is at the ankle)
MASS, HEIGHT = 75.0, 1.78
PAIRED = ("upper_arm", "forearm", "hand", "thigh", "shank")  # two of each side by side
# which table segments each link holds, for each segment count
LINKS = {
    2: [("shank", "thigh"), ("trunk", "head", "upper_arm", "forearm", "hand")],
    3: [("shank",), ("thigh",), ("trunk", "head", "upper_arm", "forearm", "hand")],
    4: [("shank",), ("thigh",), ("trunk", "upper_arm", "forearm", "hand"), ("head",)],
}
CASES = [(n, sex) for n in (2, 3, 4) for sex in ("male", "female")]


def _body(sex: str):
    """Each segment (both sides together) standing upright: mass [kg], CoM height above the ankle
    [m], inertia about its own CoM [kg m^2]; and the joint heights [m] the links start from."""
    t = TABLE[sex]
    k = HEIGHT / t["stature"]  # mm of the table -> m of this person
    L = {s: t[s][1] * k for s in t if s != "stature"}
    frac = {s: t[s][3] / 100.0 for s in L}  # CoM from the first-named (upper, standing) endpoint
    knee, hip = L["shank"], L["shank"] + L["thigh"]
    cerv = hip + L["trunk"]
    elbow, wrist = cerv - L["upper_arm"], cerv - L["upper_arm"] - L["forearm"]
    y = {  # the first endpoint is the upper one: the CoM is frac * L below it
        "shank": knee - frac["shank"] * L["shank"],
        "thigh": hip - frac["thigh"] * L["thigh"],
        "trunk": cerv - frac["trunk"] * L["trunk"],
        "head": cerv + L["head"] - frac["head"] * L["head"],
        "upper_arm": cerv - frac["upper_arm"] * L["upper_arm"],
        "forearm": elbow - frac["forearm"] * L["forearm"],
        "hand": wrist - frac["hand"] * L["hand"],
    }
    seg = {}
    for s in y:
        m = t[s][2] / 100.0 * MASS * (2 if s in PAIRED else 1)
        seg[s] = (m, y[s], m * (t[s][4] / 100.0 * L[s]) ** 2)
    return seg, {"shank": 0.0, "thigh": knee, "trunk": hip, "head": cerv}, L


def _by_hand(n: int, sex: str):
    """Per link: mass [kg], CoM from its lower joint [m], inertia about its CoM [kg m^2], CoM height
    above the ankle [m]; and the whole body's (feet excluded) mass [kg] and CoM height [m]."""
    seg, base, _ = _body(sex)
    links = []
    for parts in LINKS[n]:
        m = sum(seg[p][0] for p in parts)
        y = sum(seg[p][0] * seg[p][1] for p in parts) / m
        J = sum(seg[p][2] + seg[p][0] * (seg[p][1] - y) ** 2 for p in parts)
        links.append((m, y - base[parts[0]], J, y))
    m_all = sum(v[0] for v in seg.values())
    return links, m_all, sum(v[0] * v[1] for v in seg.values()) / m_all


@pytest.mark.parametrize("n,sex", CASES)
def test_links_match_the_table_by_hand(n, sex):
    robot = human(mass=MASS, height=HEIGHT, sex=sex, segments=n)
    links, _, _ = _by_hand(n, sex)
    assert robot.n == len(links) == n
    for link, (m, c, J, _) in zip(robot.links, links):
        assert link.mass == pytest.approx(m, abs=1e-9), link.name
        assert link.com == pytest.approx(c, abs=1e-9), link.name
        assert link.inertia == pytest.approx(J, abs=1e-9), link.name


@pytest.mark.parametrize("sex", ("male", "female"))
def test_link_lengths_stack_the_segments(sex):
    _, _, L = _body(sex)
    by_n = {2: [L["shank"] + L["thigh"], L["trunk"] + L["head"]],
            3: [L["shank"], L["thigh"], L["trunk"] + L["head"]],
            4: [L["shank"], L["thigh"], L["trunk"], L["head"]]}
    for n, lengths in by_n.items():
        robot = human(mass=MASS, height=HEIGHT, sex=sex, segments=n)
        assert [link.length for link in robot.links] == pytest.approx(lengths, abs=1e-9)


@pytest.mark.parametrize("n,sex", CASES)
def test_total_mass_is_the_body_less_the_feet(n, sex):
    robot = human(mass=MASS, height=HEIGHT, sex=sex, segments=n)
    _, m_all, _ = _by_hand(n, sex)
    feet = 2 * TABLE[sex]["foot"][2] / 100.0 * MASS
    assert robot.total_mass == pytest.approx(m_all, abs=1e-9)
    assert robot.source["feet_mass"] == pytest.approx(feet, abs=1e-9)


def test_shank_and_thigh_coms_are_measured_from_the_knee_and_the_hip():
    """de Leva's 44.59 % (shank, from the knee) and 40.95 % (thigh, from the hip), male: from the
    ankle and the knee, the lower joints of the chain, that is 55.41 % and 59.05 % of the length."""
    shanks, thighs, _ = human(mass=MASS, height=HEIGHT, sex="male", segments=3).links
    assert shanks.com / shanks.length == pytest.approx(1 - 0.4459, abs=1e-12)
    assert thighs.com / thighs.length == pytest.approx(1 - 0.4095, abs=1e-12)


@pytest.mark.parametrize("n,sex", CASES)
def test_upright_com_height_by_hand_and_by_the_symbolic_model(n, sex):
    robot = human(mass=MASS, height=HEIGHT, sex=sex, segments=n)
    links, _, y_com = _by_hand(n, sex)
    model = Model(robot)
    q0 = np.zeros(n)
    assert model.com(q0) == pytest.approx([0.0, y_com], abs=1e-9)
    assert model.link_coms(q0)[:, 1] == pytest.approx([v[3] for v in links], abs=1e-9)
    # the inertia about the ankle of the upright body, from the mass matrix
    seg, _, _ = _body(sex)
    assert model.M(q0)[0, 0] == pytest.approx(sum(J + m * y**2 for m, y, J in seg.values()), abs=1e-9)
    stature_fraction = (y_com + ANKLE_HEIGHT * HEIGHT) / HEIGHT
    assert (model.com(q0)[1] + robot.source["ankle_height"]) / HEIGHT == pytest.approx(stature_fraction, abs=1e-9)


def test_upright_com_as_a_fraction_of_stature():
    """The hand values, to 4 decimals: male 0.5932 H (0.9864 m above the ankle), female 0.5702 H."""
    for sex, expected in (("male", 0.5932), ("female", 0.5702)):
        _, _, y_com = _by_hand(3, sex)
        assert (y_com + ANKLE_HEIGHT * HEIGHT) / HEIGHT == pytest.approx(expected, abs=5e-5)


def test_the_shipped_person_file_is_the_model_it_names():
    """``balance_opt/robots/human_75kg_178cm.yaml`` says it is ``human(75, 1.78, "male", 3)``: its links,
    foot and RoT are that model's (a file left from an older model would fail here)."""
    from pathlib import Path

    import balance_opt
    from balance_opt.robot.human import human
    from balance_opt.robot.model import Robot

    shipped = Robot.from_yaml(Path(balance_opt.__file__).parent / "robots" / "human_75kg_178cm.yaml")
    built = human(75, 1.78, "male", 3)
    assert len(shipped.links) == len(built.links) == 3
    for a, b in zip(shipped.links, built.links):
        for attr in ("mass", "inertia", "length", "com", "lower", "upper"):
            assert getattr(a, attr) == pytest.approx(getattr(b, attr), rel=1e-12, abs=1e-15), (a.name, attr)
    assert shipped.foot == pytest.approx(built.foot) and shipped.rot == pytest.approx(built.rot)
