"""Imperfect sensing for a sampled controller: additive Gaussian noise and a delay of whole samples.

Wrap any controller: ``Sensed(controller, noise={"stroke_m": 1e-4}, delay_samples=2, seed=1)``. The noise
generator is seeded, so a run is repeatable; ``reset()`` restarts it and empties the delay line.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from .controllers import Controller, Floats

if TYPE_CHECKING:
    from ..machine.simulate import Sensors

NOISY_FIELDS = (
    "stroke_m",
    "stroke_velocity_m_s",
    "tub_displacement_m",
    "tub_velocity_m_s",
    "case_accel_m_s2",
    "damper_force_N",
    "drum_speed_rpm",
)


class Sensed(Controller):
    """A controller that sees noisy readings ``delay_samples`` samples late.

    Parameters
    ----------
    controller : Controller
        The controller to feed.
    noise : dict
        Standard deviation of white Gaussian noise per sensor field (SI units of that field).
    delay_samples : int
        Transport delay of the readings in samples [-] (0 for none); until the line has filled, the
        first reading is repeated.
    seed : int
        Seed of the noise generator.
    """

    def __init__(
        self, controller: Controller, noise: Mapping[str, float] | None = None, delay_samples: int = 0, seed: int = 0
    ):
        super().__init__(controller.limits)
        noise = dict(noise or {})
        for key, sigma in noise.items():
            if key not in NOISY_FIELDS:
                raise InputError(f"unknown sensor; allowed: {NOISY_FIELDS}", source="sensor noise", field=key)
            if not (np.isfinite(sigma) and sigma >= 0):
                raise InputError(
                    f"standard deviation must be a finite number >= 0, got {sigma!r}", source="sensor noise", field=key
                )
        if int(delay_samples) != delay_samples or delay_samples < 0:
            raise InputError(
                f"must be a whole number >= 0, got {delay_samples!r}", source="sensors", field="delay_samples"
            )
        self.inner, self.noise, self.delay, self.seed = controller, noise, int(delay_samples), seed
        self.name = controller.name
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.inner.reset()
        self.rng = np.random.default_rng(self.seed)
        self.line: deque[Sensors] = deque(maxlen=self.delay + 1)

    def command(self, sensors: Sensors) -> Floats:
        changes: dict[str, Any] = {}
        for key, sigma in self.noise.items():
            value = getattr(sensors, key, None)
            if value is not None and sigma > 0:
                value = np.asarray(value, dtype=float)
                changes[key] = value + sigma * self.rng.standard_normal(value.shape)
        reading = dataclasses.replace(sensors, **changes) if changes else sensors
        if not self.line:
            self.line.extend([reading] * (self.delay + 1))
        self.line.append(reading)
        return self.inner(self.line[0])
