"""Scenes the simulated line puts at the station itself, outside the conveyor's flow.

The reference box of the self-check (:func:`stage_reference_box`) and the calibration
target's poses followed by the empty belt (:func:`target_placer`) are cast by the
simulated world under keys of their own (parts use keys >= 0); a :class:`StagedScene`
is the trigger context that tells the simulated devices which one to render.
"""
from __future__ import annotations

import asyncio
from dataclasses import dataclass

from .products import Placement, product
from .scene import Scene
from .target import default_target_placements

#: the world's keys of the staged scenes (parts use ids >= 0)
REFERENCE_KEY = -2
BELT_KEY = -99
POSE_KEY0 = -100   # pose i is POSE_KEY0 - i


@dataclass
class StagedScene:
    """The trigger context of an acquisition of something the simulated line placed at
    the station itself (the reference box, a calibration pose): the simulated devices
    render world key ``key``; ``conveyor_id`` -1: the conveyor prepares its first part
    after it."""

    key: int
    truth: dict
    conveyor_id: int = -1
    sku: str = ""


def stage_reference_box(world, reference_mm) -> StagedScene:
    """Have ``world`` (:class:`~packscan.sim.world.SimWorld`) cast the reference box
    ``(length, width, height)`` mm at the station, square to the belt."""
    length, width = sorted(reference_mm[:2], reverse=True)
    placement = Placement(product("box", length=length, width=width, height=reference_mm[2]),
                          0.0, 0.0, 10.0, texture_seed=7)
    world.prepare(REFERENCE_KEY, Scene("reference box", (placement,)), 7)
    return StagedScene(REFERENCE_KEY, {"objects": [placement.truth()], "sku": ""})


def target_placer(world, target, pose_count: int, seed: int):
    """``place(index, count)`` for live calibration on the simulated line: the target
    at the default poses (:func:`~packscan.sim.target.default_target_placements`), then
    (``index == count``) the empty belt. Returns each pose's :class:`StagedScene`."""
    placements = default_target_placements(target, pose_count)

    async def place(index: int, count: int) -> StagedScene:
        if index < count:
            key, scene = POSE_KEY0 - index, Scene(f"target pose {index}", (placements[index],))
        else:
            key, scene = BELT_KEY, Scene("belt")
        await asyncio.wrap_future(world.prepare(key, scene, seed * 1000 + index))
        return StagedScene(key, scene.truth())

    return place
