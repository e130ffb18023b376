"""The ``pairs`` section: a controlled path pair (:class:`PairEntry`), its schedule of
target coordinates (:class:`CoordinateKeyframe`) and its hold with contact
(:class:`ContactConfig`).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator

from topo_nao.scenario.schema.bounds import (
    MAX_LIST,
    TARGET_DENSITY_RAD,
    TARGET_WRITHE,
    TIME_S,
    WEIGHT,
    Fraction,
    PathText,
    PlainName,
    SqueezeForce,
)
from topo_nao.scenario.schema.fields import (
    Declared,
    Expect,
    F,
    Flag,
    Number,
    Text,
    band,
    number_or_none,
    rule,
)

NAO_ARM_BODIES = ("LBicep", "LElbow", "LForeArm", "LWrist", "LGripper",
                  "RBicep", "RElbow", "RForeArm", "RWrist", "RGripper")
"""A Nao's arm bodies below the shoulders: a Nao's default holding bodies of a contact hold."""

STRAND_LINKS = tuple(f"link{i}" for i in range(1, 9))
"""A strand's links, its bodies with geoms: a strand's default holding bodies (it wraps with its whole chain)."""

HOLD_BODIES = {"nao": NAO_ARM_BODIES, "strand": STRAND_LINKS}
"""Model kind → the holding bodies of a contact hold that gives no ``bodies``
(tests/scenario/test_schema.py checks them against the models)."""


class CoordinateKeyframe(Declared):
    """A target of the topology coordinates at a time (``pairs[k].schedule[i]``).

    ``from_current`` keyframes take the coordinates measured when the keyframe's time is
    first reached (the start of a motion); otherwise writhe, center and density are all
    given. Writhe is dimensionless (crossings), center in normalised chain coordinates
    [0, 1]², density in [rad].
    """

    time: Number = F(doc="when the target is reached", unit="s", **TIME_S)
    writhe: Number | None = F(None, "target writhe (crossings; its sign follows the paths' directions)",
                              **TARGET_WRITHE)
    center: tuple[Fraction, Fraction] | None = F(None, "target center in normalised chain coordinates, "
                                                 "each in [0, 1] ((0.5, 0.5): the middle of both paths)")
    density: Number | None = F(None, "target density", unit="rad", **TARGET_DENSITY_RAD)
    from_current: Flag = F(False, "true: the coordinates measured when this time is first reached (then no "
                           "writhe, center, density)")

    model_config = dict(json_schema_extra={
        "if": {"properties": {"from_current": {"const": True}}, "required": ["from_current"]},
        "then": {"properties": {"writhe": {"type": "null"}, "center": {"type": "null"},
                                "density": {"type": "null"}}},
        "else": {"required": ["writhe", "center", "density"],
                 "properties": {"writhe": {"type": "number"}, "center": {"type": "array"},
                                "density": {"type": "number"}}}})

    @classmethod
    def rules(cls, raw):
        coordinates = ("writhe", "center", "density")
        if raw.get("from_current") is True:
            return [rule((k,), "not allowed together with from_current: true", raw[k]) for k in coordinates if k in raw]
        if raw.get("from_current") not in (None, False):
            return []  # reported by its field
        missing = [k for k in coordinates if k not in raw]
        return [rule((k,), "missing: a keyframe needs writhe, center and density (or from_current: true)")
                for k in missing]


class ContactConfig(Declared):
    """``pairs[k].contact``: a hold with contact. From ``start`` on, the holder (the robot of
    the pair's first path) closes the geoms of ``bodies`` onto the partner (the robot of the
    second path) and keeps the total normal force between the two robots inside ``force``.
    The holds of one robot pair (a mutual hold: a holds b and b holds a) share one squeeze:
    their blocks give the same ``force``, ``max_depth`` and ``approach_speed`` (a later one
    that differs is refused); ``start`` and ``clearance`` may differ, the earliest start and
    the largest clearance given apply to both."""

    bodies: tuple[Text, ...] | None = F(None, "the holder's bodies that may touch the partner (not given: a "
                                        "nao's arms below the shoulders, a strand's links link1 to link8)",
                                        min_length=1, max_length=MAX_LIST)
    onto: Annotated[tuple[Text, ...], Expect("a list of the partner's body names")] = F((), "the partner's bodies to close onto (empty: whichever is closest), "
                               "e.g. [Head]", max_length=MAX_LIST)
    clear: Annotated[tuple[Text, ...], Expect("a list of the partner's body names")] = F(
        (), "the partner's bodies the hold keeps its clearance from, never touched (e.g. [Head]: a hand "
        "resting beside it would be pinched against the shoulder)", max_length=MAX_LIST)
    clearance: Number | None = F(None, "how far the holding geoms keep from the clear bodies; inside it they "
                                 "move away (default: constraints.collision_distance)", unit="m", gt=0.0, le=0.035)
    start: Number = F(3.0, "from this time the holder closes onto the partner", unit="s", **TIME_S)
    force: Annotated[tuple[SqueezeForce, SqueezeForce], AfterValidator(band("the lower bound must not exceed "
                                                                            "the upper"))] = F(
        (0.5, 3.0), "band [f_min, f_max] of the total normal force between the two robots", unit="N")
    max_depth: Number = F(0.02, "largest depth the controller plans the holding geoms into the partner "
                          "(the servo error that squeezes)", unit="m", gt=0.0, le=0.1)
    approach_speed: Number = F(0.1, "how fast each limb's approach row closes its holding geoms onto the "
                               "partner (and a clear body's pairs move apart), at most this times control_dt "
                               "a frame; a neck hold closes from farther away than a trunk hold",
                               unit="m/s", gt=0.0, le=1.0)

    @classmethod
    def rules(cls, raw):
        onto, clear = raw.get("onto"), raw.get("clear")
        if raw.get("clearance") is not None and not clear:
            return [rule(("clearance",), "needs clear: the clearance is kept from the clear bodies, and there are none",
                         raw.get("clearance"))]
        if not (isinstance(onto, list) and isinstance(clear, list)):
            return []
        both = sorted({b for b in clear if isinstance(b, str)} & {b for b in onto if isinstance(b, str)})
        return [rule(("clear",), f"{both[0]} is also in onto; a body is closed onto or kept clear of, not both",
                     clear)] if both else []


class PairEntry(Declared):
    """``pairs[k]``: a controlled path pair, the writhe matrix of ``paths[0]`` against
    ``paths[1]``; at least one of the two paths is on a controlled robot (the controller
    moves the coordinates through it)."""

    name: PlainName | None = F(None, "label in metrics and recordings (default: pair<k>, k its index)")
    paths: Annotated[tuple[PathText, PathText], Expect("a list of two '<robot>/<path>'")] = F(doc="the two paths '<robot>/<path>' (usually of two robots); rows of "
                                         "the writhe matrix belong to the first")
    weight: Number = F(1.0, "weight of this pair's writhe-matrix error in the QP objective; times "
                       "controller.writhe_weight at most 1e4 and times controller.writhe_sum_weight at most 1e6 "
                       "(past them the QP fails, measured)", **WEIGHT)
    schedule: list[CoordinateKeyframe] = F(doc="keyframes of target coordinates, times increasing, linear in "
                                           "between, the last one held", min_length=1, max_length=MAX_LIST)
    contact: ContactConfig | None = F(None, "a hold with contact (the first path's robot holds the second's); "
                                      "absent or null: none")

    @classmethod
    def rules(cls, raw):
        schedule = raw.get("schedule")
        if not isinstance(schedule, list) or len(schedule) > MAX_LIST:
            return []
        out, previous = [], None
        for i, keyframe in enumerate(schedule):
            time = number_or_none(keyframe.get("time")) if isinstance(keyframe, dict) else None
            if time is None:
                continue
            if i == 0 and keyframe.get("from_current") is True and time > 0:
                out.append(rule(("schedule", 0, "time"), f"a first keyframe with from_current must be at time 0, "
                                f"not {time:g} (there is no target before it); add {{time: 0, from_current: true}} "
                                "first", time))
            if previous is not None and time <= previous:
                out.append(rule(("schedule", i, "time"), f"{keyframe['time']} is not after the previous keyframe's "
                                f"{previous}; keyframe times must increase", time))
            previous = time
        return out
