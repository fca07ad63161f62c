"""The robot description: an n-link inverted pendulum on a flat, massless foot.

Conventions (SI units throughout):

* x points forward (toes at +x), y up; the ankle joint sits at the origin and
  the foot is flat at height 0.
* ``q = (theta_1, ..., theta_n)`` are relative joint angles [rad], all zero when
  the robot stands fully upright.  The absolute angle of link i from the
  vertical is ``phi_i = sum_{k<=i} s_k * theta_k`` with the per-joint sign
  ``s_k`` (``Link.sign``).  A positive ``phi`` leans a link toward +x.
* ``Link.com`` is the distance [m] from the proximal joint to the link's centre
  of mass along the link and ``Link.com_perp`` [m] its offset perpendicular to
  the link, positive toward +x when the link is upright: the CoM of link i sits
  at ``p_{i-1} + com (sin phi_i, cos phi_i) + com_perp (cos phi_i, -sin phi_i)``.
  ``Link.inertia`` [kg m^2] is about that centre of mass.
* The support polygon (``foot``) and the Region of Trust (``rot``) are intervals
  of the ground x axis [m]; the RoT lies inside the support polygon.
* Joint limits: ``lower <= q <= upper`` per joint and linear inequalities
  ``coeffs . q >= min`` (``LinearConstraint``), used by pose optimisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

import yaml

from balance_opt._util.textfiles import MAX_YAML_BYTES, read_text
from balance_opt._util.yamlfile import parse_yaml
from balance_opt.errors import RobotError
from balance_opt.options import finite_number
from balance_opt.robot import schema as robot_schema
from balance_opt.robot import shipped

__all__ = ["Link", "LinearConstraint", "Robot", "MAX_JOINT_ANGLE", "MAX_LINK_LENGTH", "MAX_LINK_MASS", "MAX_FOOT",
           "MAX_GRAVITY"]

# The plausible range of a humanoid's numbers: beyond these a value is in another unit (degrees, cm, mm,
# grams, cm/s^2), never a robot anyone means; each is refused with the conversion it suggests.
MAX_JOINT_ANGLE = 2 * math.pi  # [rad] |lower|, |upper| of a joint, |min| of a linear constraint
MAX_LINK_LENGTH = 5.0  # [m] a link's length, CoM offsets and radius of gyration sqrt(inertia / mass)
MAX_LINK_MASS = 500.0  # [kg] one link
MAX_FOOT = 1.0  # [m] how far the heel and the toe may reach from the ankle
MAX_GRAVITY = 100.0  # [m/s^2] (the Earth's 9.81; the Sun's surface 274)


def _angle_hint(value: float, what: str = "angles") -> str:
    """The unit of an angle, with the value read in degrees where that is an angle (|value| <= 360)."""
    return f"{what} are in radians" + (f" ({value:g} deg = {math.radians(value):.4f} rad)" if abs(value) <= 360 else "")


def _length_hint(value: float) -> str:
    """The unit of a length, with the value read in cm and mm where those give a humanoid's length."""
    reads = [f"{value:g} {unit} = {value / scale:g} m" for unit, scale in (("cm", 100), ("mm", 1000))
             if abs(value) / scale <= MAX_LINK_LENGTH]
    return "lengths are in metres" + (f" ({', '.join(reads)})" if reads else "")


@dataclass(frozen=True)
class Link:
    """One rigid link of the chain, from joint i-1 (its lower end; joint 0 is the ankle) to joint i.

    The values are checked where the link enters a :class:`Robot` (a :class:`~balance_opt.errors.RobotError`
    names the robot, the link, the field and the rule).

    Parameters
    ----------
    mass : float
        Mass m_i [kg], > 0 and at most 500 (:data:`MAX_LINK_MASS`; more is grams, not kilograms).
    inertia : float
        Moment of inertia J_i about the link's centre of mass [kg m^2], >= 0, with a radius of gyration
        ``sqrt(inertia / mass)`` of at most 5 m.
    length : float
        Length l_i from joint i-1 to joint i [m], > 0 and at most 5 (:data:`MAX_LINK_LENGTH`; more is cm
        or mm, not metres).
    com : float
        Distance l_c,i from joint i-1 to the link's centre of mass along the link [m], in [0, length].
    sign : int
        Sign s_i (+1 or -1) of the relative angle theta_i in the absolute angles
        ``phi_i = sum_{k<=i} s_k theta_k``.
    lower, upper : float
        Joint limits on theta_i [rad], within [-2 pi, 2 pi] (:data:`MAX_JOINT_ANGLE`; a larger value is in
        degrees), used by pose optimisation (and by ``Criteria.joint_limits``).
    name : str
        Human-readable name ("shanks", ...).
    com_perp : float
        Offset of the centre of mass perpendicular to the link [m], positive toward
        +x when the link is upright (along ``(cos phi_i, -sin phi_i)``); 0 puts the
        CoM on the joint-to-joint line (the paper's models). Converted URDF models
        need it: a real link's CoM is rarely on the line between its joints.

    Examples
    --------
    The shanks of the paper's Table I:

    >>> from balance_opt import Link
    >>> shanks = Link(mass=8.934, inertia=0.163, length=0.422, com=0.230, lower=0.0, upper=1.5708, name="shanks")
    >>> round(shanks.com / shanks.length, 3)
    0.545
    """

    mass: float
    inertia: float
    length: float
    com: float
    sign: int = 1
    lower: float = -math.pi
    upper: float = math.pi
    name: str = ""
    com_perp: float = 0.0


@dataclass(frozen=True)
class LinearConstraint:
    """The linear pose constraint ``sum_k coeffs[k] * theta_k >= min`` on the joint angles.

    Pose optimisation keeps every setpoint inside it; a :class:`~balance_opt.sim.simulator.Simulator`
    refuses a setpoint that breaks it (unless ``allow_infeasible``).

    Parameters
    ----------
    coeffs : tuple of float
        One coefficient per joint [-].
    min : float
        The smallest value of the combination [rad], within [-2 pi, 2 pi].

    Examples
    --------
    Atlas's torso may not lean back beyond upright, ``theta_1 - theta_2 + theta_3 >= 0``:

    >>> from balance_opt import LinearConstraint
    >>> torso = LinearConstraint(coeffs=(1.0, -1.0, 1.0), min=0.0)
    >>> q = (0.3546, 1.2473, 1.6096)  # [rad]
    >>> sum(c * t for c, t in zip(torso.coeffs, q)) >= torso.min
    True
    """

    coeffs: tuple[float, ...]
    min: float = 0.0


@dataclass(frozen=True)
class Robot:
    """An n-link sagittal-plane humanoid model standing on a flat massless foot.

    The ankle joint is at the origin, x points forward (toes at +x), y up; the foot is flat at
    height 0. The robot is a frozen dataclass: ``dataclasses.replace`` makes variants (re-validated).

    Parameters
    ----------
    links : tuple of Link
        Links from the ankle upward (n >= 1).
    foot : (float, float)
        Support polygon [x_heel, x_toe] [m], -1 <= x_heel < 0 < x_toe <= 1 (:data:`MAX_FOOT`); the ankle is
        at x = 0.
    rot : (float, float)
        Region of Trust [x_min, x_max] [m], inside the support polygon, with x_min < 0 < x_max.
    gravity : float
        Gravitational acceleration g [m/s^2], > 0 and at most 100 (:data:`MAX_GRAVITY`).
    constraints : tuple of LinearConstraint
        Linear pose constraints ``coeffs . q >= min``, each with one coefficient per link.
    name : str
        Name of the robot.
    source : mapping or None
        Where the numbers come from (a converted URDF: file, package version,
        joints, reference configuration, approximations). Kept verbatim in
        YAML under ``source:``; it never enters the dynamics.

    Raises
    ------
    RobotError
        A value that cannot be used (a mass <= 0, a CoM off its link, a RoT outside the foot, ...) or one
        outside a humanoid's range that another unit explains (a joint limit beyond 2 pi rad: degrees; a
        link over 5 m: cm or mm; a link over 500 kg: grams); the message names the robot, the link as
        ``links[i]`` (0-based, as the sweep keys ``robot.links[0].mass``), the field, the unit and the rule
        (and the conversion it suggests).

    See Also
    --------
    balance_opt.dynamics.model.Model : the equations of motion of a robot.

    Examples
    --------
    A one-link inverted pendulum, and the paper's Atlas:

    >>> from balance_opt import Link, Robot
    >>> body = Link(mass=60.0, inertia=5.0, length=1.0, com=0.9, name="body")
    >>> pendulum = Robot(links=(body,), name="one-link")
    >>> pendulum.n, pendulum.total_mass, pendulum.rot
    (1, 60.0, (-0.04, 0.18))
    >>> Robot.atlas().signs
    (1, -1, 1)
    """

    links: tuple[Link, ...]
    foot: tuple[float, float] = (-0.05, 0.20)
    rot: tuple[float, float] = (-0.04, 0.18)
    gravity: float = 9.81
    constraints: tuple[LinearConstraint, ...] = ()
    name: str = "robot"
    source: Any = field(default=None, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "constraints", tuple(self.constraints))
        for key in ("foot", "rot"):
            value = getattr(self, key)
            try:
                pair = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise RobotError(
                    f"robot {self.name!r}: {key} must be two numbers [x_min, x_max] in metres, got {value!r}"
                ) from None
            object.__setattr__(self, key, pair)
        self._validate()

    # ------------------------------------------------------------------ basics
    @property
    def n(self) -> int:
        """Number of links (= joints = generalised coordinates)."""
        return len(self.links)

    @property
    def signs(self) -> tuple[int, ...]:
        """The per-joint signs s_k (+1 or -1), ankle first."""
        return tuple(int(link.sign) for link in self.links)

    @property
    def total_mass(self) -> float:
        """The mass of all links [kg] (the massless foot adds none)."""
        return float(sum(link.mass for link in self.links))

    @property
    def lower(self) -> tuple[float, ...]:
        """The lower joint limits [rad], one per joint."""
        return tuple(float(link.lower) for link in self.links)

    @property
    def upper(self) -> tuple[float, ...]:
        """The upper joint limits [rad], one per joint."""
        return tuple(float(link.upper) for link in self.links)

    def parameters(self) -> list[float]:
        """The numeric parameter vector the symbolic model takes.

        Returns
        -------
        list of float
            ``[m_1..m_n, J_1..J_n, l_1..l_n, lc_1..lc_n, g, lp_1..lp_n]`` (5n + 1 numbers; lp = ``com_perp``)
            in [kg], [kg m^2], [m], [m], [m/s^2] and [m].

        Examples
        --------
        >>> from balance_opt import Robot
        >>> p = Robot.atlas().parameters()
        >>> len(p), p[0], p[12]
        (16, 8.934, 9.81)
        """
        out: list[float] = []
        for attr in ("mass", "inertia", "length", "com"):
            out.extend(float(getattr(link, attr)) for link in self.links)
        out.append(float(self.gravity))
        out.extend(float(link.com_perp) for link in self.links)
        return out

    def with_rot(self, rot: Sequence[float]) -> "Robot":
        """A copy of the robot with another Region of Trust.

        Parameters
        ----------
        rot : sequence of float
            The new RoT [x_min, x_max] [m], inside the support polygon, with x_min < 0 < x_max.

        Returns
        -------
        Robot
            The same robot with ``rot`` replaced.

        Raises
        ------
        RobotError
            A RoT that is not two numbers x_min < x_max inside the foot around the ankle.

        Examples
        --------
        >>> from balance_opt import Robot
        >>> Robot.atlas().with_rot((-0.04, 0.15)).rot
        (-0.04, 0.15)
        """
        pair = tuple(rot)
        if len(pair) != 2:
            raise RobotError(f"robot {self.name!r}: rot must be [x_min, x_max] with x_min < x_max, got {list(pair)}")
        return replace(self, rot=pair)

    # ------------------------------------------------------------ validation
    @staticmethod
    def _validate_link(where: str, i: int, link: "Link") -> None:
        """The values of ``links[i]`` (0-based) of robot ``where``: finite, positive, in a humanoid's range,
        the CoM on the link, the sign, the limits in radians."""
        at = f"{where}, links[{i}]" + (f" ({link.name})" if link.name else "")
        for attr in ("mass", "inertia", "length", "com", "com_perp", "lower", "upper"):
            value = getattr(link, attr)
            try:
                finite_number(value)
            except ValueError:
                raise RobotError(f"{at}: {attr} must be a finite number, got {value!r}") from None
        if link.mass <= 0:
            raise RobotError(f"{at}: mass must be > 0 kg, got {link.mass}")
        if link.mass > MAX_LINK_MASS:
            grams = f" ({link.mass:g} g = {link.mass / 1000:g} kg)" if link.mass / 1000 <= MAX_LINK_MASS else ""
            raise RobotError(f"{at}: mass = {link.mass:g} kg is over {MAX_LINK_MASS:g} kg, more than any humanoid's "
                             f"link; masses are in kilograms{grams}")
        if link.length <= 0:
            raise RobotError(f"{at}: length must be > 0 m, got {link.length}")
        for attr in ("length", "com", "com_perp"):
            value = abs(getattr(link, attr))
            if value > MAX_LINK_LENGTH:
                raise RobotError(f"{at}: {attr} = {getattr(link, attr):g} m is over {MAX_LINK_LENGTH:g} m, longer than "
                                 f"any humanoid's link; {_length_hint(getattr(link, attr))}")
        if link.inertia < 0:
            raise RobotError(f"{at}: inertia about the CoM must be >= 0 kg m^2, got {link.inertia}")
        gyration = math.sqrt(link.inertia / link.mass)
        if gyration > MAX_LINK_LENGTH:
            cm2 = (f" ({link.inertia:g} kg cm^2 = {link.inertia * 1e-4:g} kg m^2)"
                   if gyration / 100 <= MAX_LINK_LENGTH else "")
            raise RobotError(f"{at}: inertia = {link.inertia:g} kg m^2 gives a radius of gyration "
                             f"sqrt(inertia / mass) = {gyration:.3g} m, over {MAX_LINK_LENGTH:g} m; inertias are in "
                             f"kg m^2{cm2}")
        if not 0 <= link.com <= link.length:
            raise RobotError(
                f"{at}: CoM offset com={link.com} m lies outside the link; "
                f"it must be between 0 and the length {link.length} m"
            )
        if link.sign not in (1, -1):
            raise RobotError(f"{at}: sign must be +1 or -1, got {link.sign!r}")
        for attr in ("lower", "upper"):
            value = getattr(link, attr)
            if abs(value) > MAX_JOINT_ANGLE:
                raise RobotError(f"{at}: {attr} = {value:g} rad is beyond 2 pi rad ({MAX_JOINT_ANGLE:.4f}); "
                                 f"{_angle_hint(value, 'joint limits')}")
        if link.lower > link.upper:
            raise RobotError(f"{at}: joint limits contradict: lower={link.lower} > upper={link.upper} rad")

    def _validate(self) -> None:
        where = f"robot {self.name!r}"
        if self.n < 1:
            raise RobotError(f"{where}: needs at least one link; 'links' is empty")
        for i, link in enumerate(self.links):
            self._validate_link(where, i, link)
        if len(self.foot) != 2 or not self.foot[0] < 0 < self.foot[1]:
            raise RobotError(
                f"{where}: foot must be [x_heel, x_toe] with x_heel < 0 < x_toe (the ankle is at 0), "
                f"got {list(self.foot)}"
            )
        if len(self.rot) != 2 or not self.rot[0] < self.rot[1]:
            raise RobotError(f"{where}: rot must be [x_min, x_max] with x_min < x_max, got {list(self.rot)}")
        if not max(-self.foot[0], self.foot[1]) <= MAX_FOOT:
            far = self.foot[0] if -self.foot[0] > self.foot[1] else self.foot[1]
            raise RobotError(f"{where}: foot {list(self.foot)} m reaches {abs(far):g} m from the ankle, over "
                             f"{MAX_FOOT:g} m, more than any humanoid's foot; {_length_hint(far)}")
        if not (self.foot[0] <= self.rot[0] and self.rot[1] <= self.foot[1]):
            raise RobotError(
                f"{where}: the Region of Trust {list(self.rot)} must lie inside the support polygon "
                f"(foot) {list(self.foot)}"
            )
        if not self.rot[0] < 0 < self.rot[1]:
            raise RobotError(
                f"{where}: the Region of Trust {list(self.rot)} must contain the ankle x = 0 so that a "
                f"CoP on each of its edges can be commanded"
            )
        try:
            gravity = finite_number(self.gravity)
        except ValueError:
            raise RobotError(f"{where}: gravity must be a finite number [m/s^2], got {self.gravity!r}") from None
        if not gravity > 0:
            raise RobotError(f"{where}: gravity must be > 0 m/s^2, got {self.gravity!r}")
        if gravity > MAX_GRAVITY:
            cm = f" ({gravity:g} cm/s^2 = {gravity / 100:g} m/s^2)" if gravity / 100 <= MAX_GRAVITY else ""
            raise RobotError(f"{where}: gravity = {gravity:g} m/s^2 is over {MAX_GRAVITY:g} m/s^2; gravity is in "
                             f"m/s^2{cm}")
        for j, con in enumerate(self.constraints):
            if len(con.coeffs) != self.n:
                raise RobotError(
                    f"{where}, constraints[{j}]: coeffs has {len(con.coeffs)} entries; it needs one per link ({self.n})"
                )
            if not abs(con.min) <= MAX_JOINT_ANGLE:
                raise RobotError(f"{where}, constraints[{j}]: min = {con.min:g} rad is beyond 2 pi rad "
                                 f"({MAX_JOINT_ANGLE:.4f}); {_angle_hint(con.min)}")

    # ------------------------------------------------------------- built-ins
    @classmethod
    def atlas(cls) -> "Robot":
        """The paper's three-link Atlas model (Table I) with the joint limits of Eq. (15).

        Signs s = (+1, -1, +1): theta_1 leans the shank forward, theta_2 is knee
        flexion, theta_3 hip flexion; the torso angle is theta_1 - theta_2 + theta_3.
        The foot is [-0.05, 0.20] m, the Region of Trust [-0.04, 0.18] m, g = 9.81 m/s^2.

        Returns
        -------
        Robot
            Shanks, thighs and torso (88.017 kg in all), the joint limits theta_1 in [0, pi/2] and
            theta_2, theta_3 in [0, pi] rad, and the constraint theta_1 - theta_2 + theta_3 >= 0.

        Examples
        --------
        >>> from balance_opt import Robot
        >>> atlas = Robot.atlas()
        >>> [link.name for link in atlas.links], round(atlas.total_mass, 3)
        (['shanks', 'thighs', 'torso'], 88.017)
        """
        pi = math.pi
        return cls(
            name="atlas",
            links=(
                Link(8.934, 0.163, 0.422, 0.230, sign=1, lower=0.0, upper=pi / 2, name="shanks"),
                Link(17.093, 0.311, 0.424, 0.199, sign=-1, lower=0.0, upper=pi, name="thighs"),
                Link(61.990, 3.420, 0.752, 0.322, sign=1, lower=0.0, upper=pi, name="torso"),
            ),
            constraints=(LinearConstraint((1.0, -1.0, 1.0), 0.0),),
        )

    @classmethod
    def builtin(cls, name: str) -> "Robot":
        """A robot by name: ``atlas`` (:meth:`atlas`) or a shipped robot file (:mod:`balance_opt.robot.shipped`).

        Parameters
        ----------
        name : str
            ``atlas``, or the name of a file ``balance_opt/robots/NAME.yaml`` (``talos``, ``g1``, ``romeo``,
            ``human_75kg_178cm``; ``balance-opt robots`` lists them).

        Returns
        -------
        Robot
            The robot of that name, read from the package's resources (as installed, not from a source
            folder).

        Raises
        ------
        RobotError
            An unknown name; the message lists the names there are.

        Examples
        --------
        >>> from balance_opt import Robot
        >>> Robot.builtin("atlas") == Robot.atlas()
        True
        >>> Robot.builtin("talos").n, Robot.builtin("talos").name
        (3, 'talos')
        """
        if name == "atlas":
            return cls.atlas()
        if name not in shipped.names():
            raise RobotError(f"unknown robot name {name!r}; the shipped robots are {', '.join(cls.names())} "
                             f"(or give a robot YAML file)")
        where = shipped.location(name)
        data = parse_yaml(shipped.text(name), where, RobotError, echo_problem=False)
        return cls.from_dict(data, source=where)

    @staticmethod
    def names() -> tuple[str, ...]:
        """The names :meth:`builtin` and :meth:`load` know: ``atlas`` and every shipped robot file, sorted.

        Returns
        -------
        tuple of str
            The names (``("atlas", "g1", "human_75kg_178cm", "romeo", "talos")``).

        Examples
        --------
        >>> from balance_opt import Robot
        >>> "talos" in Robot.names()
        True
        """
        return tuple(sorted({"atlas", *shipped.names()}))

    @classmethod
    def load(cls, spec: str | Path, folder: str | Path | None = None) -> "Robot":
        """A robot from a name (``atlas``, ``talos``, ...) or the path of a robot YAML file.

        A bare name (``talos``) always names a shipped robot. A bare file name (``talos.yaml``) is the
        file where one exists (relative to ``folder``), else the shipped robot of that name; a path with
        a folder in it (``./talos.yaml``, ``robots/talos.yaml``) is always a file.

        Parameters
        ----------
        spec : str or Path
            A name of :meth:`names`, ``NAME.yaml``, or a YAML file in the layout of :meth:`to_yaml` (what
            ``--robot`` and a study's ``robot:`` take).
        folder : str or Path, optional
            The folder a relative path is taken from [default: the working directory]; a study passes its
            own folder.

        Returns
        -------
        Robot
            The named robot, or the one the file describes.

        Raises
        ------
        RobotError
            Neither a name nor an existing file (the message lists the names), or a file that is not a
            valid robot.

        Examples
        --------
        >>> from balance_opt import Robot
        >>> Robot.load("atlas").name, Robot.load("talos.yaml") == Robot.load("talos")
        ('atlas', True)
        """
        spec_s = str(spec)
        path = Path(spec_s)
        if folder is not None and not path.is_absolute():
            path = Path(folder) / path
        name = "atlas" if spec_s == "atlas" else shipped.name_of(spec_s)
        if name is not None and not (spec_s.endswith(".yaml") and path.exists()):
            return cls.builtin(name)
        if not path.exists():
            looked = "" if str(path) == spec_s else f"; looked for {path}"
            raise RobotError(f"{spec_s!r} is neither a robot name ({', '.join(cls.names())}; balance-opt robots "
                             f"lists them) nor an existing robot YAML file{looked}")
        return cls.from_yaml(path)

    # ------------------------------------------------------------------ YAML
    def to_dict(self) -> dict[str, Any]:
        """The robot as plain data: the layout of a robot YAML file (:meth:`from_dict` reads it back).

        Returns
        -------
        dict
            ``name``, ``gravity`` [m/s^2], ``foot`` and ``rot`` [m], ``links`` (each ``name``, ``mass`` [kg],
            ``inertia`` [kg m^2], ``length``, ``com`` and a nonzero ``com_perp`` [m], ``sign``, ``lower`` and
            ``upper`` [rad]), ``constraints`` (``coeffs``, ``min`` [rad]), and ``source`` where given.

        Examples
        --------
        >>> from balance_opt import Robot
        >>> d = Robot.atlas().to_dict()
        >>> d["foot"], d["links"][0]["mass"]
        ([-0.05, 0.2], 8.934)
        """
        out: dict[str, Any] = {"source": self.source} if self.source is not None else {}
        return out | {
            "name": self.name,
            "gravity": float(self.gravity),
            "foot": list(self.foot),
            "rot": list(self.rot),
            "links": [
                {
                    "name": link.name,
                    "mass": float(link.mass),
                    "inertia": float(link.inertia),
                    "length": float(link.length),
                    "com": float(link.com),
                    **({"com_perp": float(link.com_perp)} if link.com_perp else {}),
                    "sign": int(link.sign),
                    "lower": float(link.lower),
                    "upper": float(link.upper),
                }
                for link in self.links
            ],
            "constraints": [{"coeffs": [float(c) for c in con.coeffs], "min": float(con.min)}
                            for con in self.constraints],
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "robot description") -> "Robot":
        """A robot from plain data in the layout of :meth:`to_dict` (a parsed robot YAML file).

        Parameters
        ----------
        data : mapping
            ``links`` (required), and optionally ``name``, ``gravity``, ``foot``, ``rot``, ``constraints``,
            ``source``; the keys and units of :meth:`to_dict`.
        source : str
            What the messages call the data (a file name).

        Returns
        -------
        Robot
            The robot the data describes.

        Raises
        ------
        RobotError
            A missing or unknown key, a value of the wrong type or out of range; the message starts with
            ``source``.

        Examples
        --------
        >>> from balance_opt import Robot
        >>> Robot.from_dict(Robot.atlas().to_dict()) == Robot.atlas()
        True
        """
        try:  # the file's layout (keys, lists, pairs); the values are checked by Link and Robot
            parsed = robot_schema.parse(data, Link)
        except ValueError as exc:
            raise RobotError(f"{source}: {exc}") from None
        links = [Link(**(entry.model_dump() | {"name": str(entry.name)})) for entry in parsed.links]
        constraints = []
        for j, raw in enumerate(data.get("constraints") or []):
            try:
                constraints.append(LinearConstraint(tuple(float(c) for c in raw["coeffs"]), float(raw.get("min", 0.0))))
            except (TypeError, ValueError):
                raise RobotError(
                    f"{source}: constraints[{j}]: coeffs must be a list of numbers (one per link) and min a number"
                ) from None
        kwargs: dict[str, Any] = {"links": tuple(links), "constraints": tuple(constraints)}
        for key in ("name", "gravity", "foot", "rot", "source"):
            if key in data:
                kwargs[key] = data[key]
        try:
            return cls(**kwargs)
        except RobotError as exc:
            raise RobotError(f"{source}: {exc}") from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Robot":
        """Read a robot from a YAML file (the layout of :meth:`to_yaml`).

        The file is at most 10 MB of a regular file (``/dev/zero`` or a pipe is refused unread), read
        by the toolkit's YAML loader (:func:`balance_opt._util.yamlfile.parse_yaml`: a key given twice,
        deep nesting or alias bombs are refused).

        Parameters
        ----------
        path : str or Path
            The robot YAML file.

        Returns
        -------
        Robot
            The robot it describes.

        Raises
        ------
        RobotError
            One line naming the file and the problem.
        """
        path = Path(path)
        text = read_text(path, "is a folder, not a robot YAML file", "cannot read this robot file", RobotError,
                         MAX_YAML_BYTES, "robot YAML file")
        try:  # the position only for a syntax error: the file's lines are not echoed
            data = parse_yaml(text, str(path), RobotError, echo_problem=False)
        except RobotError as exc:
            raise RobotError(f"{exc}; not a robot file?" if ": not valid YAML" in str(exc) else str(exc)) from None
        return cls.from_dict(data, source=str(path))

    def to_yaml(self, path: str | Path) -> None:
        """Write the robot to a YAML file that :meth:`from_yaml` reads back.

        Parameters
        ----------
        path : str or Path
            The file to write (replaced if it exists).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from balance_opt import Robot
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "atlas.yaml"
        >>> Robot.atlas().to_yaml(path)
        >>> Robot.from_yaml(path) == Robot.atlas()
        True
        """
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
