"""Belief-function parameters: the data file on the host, traced scalars in the kernels."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import jax_dataclasses as jdc
import numpy as np
import yaml

EFFECTORS = ("hand", "foot")
_DEFAULT_FILE = Path(__file__).with_name("params.yaml")


@jdc.pytree_dataclass
class BeliefParams:
    """Traced parameters of Theta_Support for one effector (a sweep does not recompile)."""

    cos_tilt_lo: jax.Array
    """Cosine of the normal's tilt from +z with no horizontal evidence. Shape: ()."""
    cos_tilt_hi: jax.Array
    """Cosine of the tilt with full horizontal evidence. Shape: ()."""
    horizontal_certainty: jax.Array
    """Certainty of Theta_Horizontal. Shape: ()."""
    area_lo: jax.Array
    """Area (m^2) where size evidence for immobility starts. Shape: ()."""
    area_hi: jax.Array
    """Area (m^2) of full size evidence. Shape: ()."""
    area_certainty: jax.Array
    """Certainty of the size evidence. Shape: ()."""
    extent_lo: jax.Array
    """Longest extent (m) where structure evidence starts. Shape: ()."""
    extent_hi: jax.Array
    """Longest extent (m) of full structure evidence. Shape: ()."""
    extent_certainty: jax.Array
    """Certainty of the structure evidence. Shape: ()."""
    margin_full: jax.Array
    """Footprint clearance (m) to the boundary for full fit evidence. Shape: ()."""
    fit_certainty: jax.Array
    """Certainty of the footprint fit. Shape: ()."""
    cos_ee_tilt_lo: jax.Array
    """Cosine of effector-axis tilt against the normal with no evidence. Shape: ()."""
    cos_ee_tilt_hi: jax.Array
    """Cosine of effector-axis tilt with full evidence. Shape: ()."""
    ee_tilt_certainty: jax.Array
    """Certainty of the effector orientation evidence. Shape: ()."""
    contact_lo: jax.Array
    """Distance (m) from the plane with no contact evidence. Shape: ()."""
    contact_hi: jax.Array
    """Distance (m) from the plane with full contact evidence. Shape: ()."""
    contact_certainty: jax.Array
    """Certainty of the contact evidence. Shape: ()."""
    half_size: jax.Array
    """Footprint half-sizes along the effector's x and y axes (m). Shape: (2,)."""
    height_band: jax.Array
    """Height above the floor: no evidence below [0], full from [1] to [2], none above [3] (m). Shape: (4,)."""
    height_certainty: jax.Array
    """Certainty of the height evidence (1 with an unbounded band: neutral). Shape: ()."""


@dataclass(frozen=True)
class AffordanceParams:
    """Host-side parameters (from ``params.yaml``) for both effectors and the sampling."""

    raw: dict[str, Any]
    """The parsed data file."""

    @classmethod
    def load(cls, path: str | Path | None = None) -> AffordanceParams:
        """Read a parameter file (default: the shipped ``params.yaml``)."""
        path = Path(path) if path is not None else _DEFAULT_FILE
        if not path.is_file():
            raise ValueError(f"affordance parameter file {str(path)!r} does not exist")
        with open(path) as f:
            raw = yaml.safe_load(f)
        params = cls(raw=raw)
        params.validate()
        return params

    def with_effectors(self, overrides: dict) -> AffordanceParams:
        """These parameters with a robot's effector values (a profile's ``affordance``:
        effector -> {half_size, height_band}) in place of the file's; no overrides: self."""
        if not overrides:
            return self
        raw = copy.deepcopy(self.raw)
        for eff, spec in overrides.items():
            if eff not in raw.get("effectors", {}):
                raise ValueError(f"unknown effector {eff!r}; available: {sorted(raw['effectors'])}")
            raw["effectors"][eff].update(copy.deepcopy(spec))
        params = AffordanceParams(raw=raw)
        params.validate()
        return params

    def _get(self, section: str, key: str) -> float:
        try:
            v = float(self.raw[section][key])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"affordance parameters: missing {section}.{key}") from exc
        if not math.isfinite(v):
            raise ValueError(f"affordance parameters: {section}.{key} = {v} is not finite")
        return v

    def validate(self) -> None:
        for section, keys in {
            "sampling": ("spacing", "n_yaw", "max_edges"),
            "horizontal": ("tilt_lo_deg", "tilt_hi_deg", "certainty"),
            "fixed": (
                "area_lo",
                "area_hi",
                "area_certainty",
                "extent_lo",
                "extent_hi",
                "extent_certainty",
            ),
            "platform": (
                "margin_full",
                "fit_certainty",
                "tilt_lo_deg",
                "tilt_hi_deg",
                "tilt_certainty",
                "contact_lo",
                "contact_hi",
                "contact_certainty",
            ),
        }.items():
            for k in keys:
                self._get(section, k)
        if self.spacing <= 0:
            raise ValueError(
                f"affordance parameters: sampling.spacing must be > 0, got {self.spacing}"
            )
        if self.n_yaw < 1 or self.max_edges < 3:
            raise ValueError(
                "affordance parameters: need sampling.n_yaw >= 1 and sampling.max_edges >= 3"
            )
        for eff in EFFECTORS:
            self.half_size(eff)

    @property
    def spacing(self) -> float:
        return self._get("sampling", "spacing")

    @property
    def n_yaw(self) -> int:
        return int(self._get("sampling", "n_yaw"))

    @property
    def max_edges(self) -> int:
        return int(self._get("sampling", "max_edges"))

    @property
    def lam(self) -> float:
        return float(self.raw.get("lam", 0.5))

    def half_size(self, effector: str) -> np.ndarray:
        effs = self.raw.get("effectors", {})
        if effector not in effs:
            raise ValueError(f"unknown effector {effector!r}; available: {sorted(effs)}")
        hs = np.asarray(effs[effector].get("half_size"), dtype=np.float64)
        if hs.shape != (2,) or not np.all(np.isfinite(hs)) or np.any(hs < 0):
            raise ValueError(
                f"affordance parameters: effectors.{effector}.half_size must be 2 lengths >= 0"
            )
        return hs

    def belief_params(self, effector: str) -> BeliefParams:
        """The traced kernel parameters for ``effector`` ("hand" or "foot")."""
        if effector not in EFFECTORS:
            raise ValueError(f"unknown effector {effector!r}; available: {list(EFFECTORS)}")
        g = self._get
        cosd = lambda d: math.cos(math.radians(d))  # noqa: E731
        f = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        return BeliefParams(
            cos_tilt_lo=f(cosd(g("horizontal", "tilt_lo_deg"))),
            cos_tilt_hi=f(cosd(g("horizontal", "tilt_hi_deg"))),
            horizontal_certainty=f(g("horizontal", "certainty")),
            area_lo=f(g("fixed", "area_lo")),
            area_hi=f(g("fixed", "area_hi")),
            area_certainty=f(g("fixed", "area_certainty")),
            extent_lo=f(g("fixed", "extent_lo")),
            extent_hi=f(g("fixed", "extent_hi")),
            extent_certainty=f(g("fixed", "extent_certainty")),
            margin_full=f(g("platform", "margin_full")),
            fit_certainty=f(g("platform", "fit_certainty")),
            cos_ee_tilt_lo=f(cosd(g("platform", "tilt_lo_deg"))),
            cos_ee_tilt_hi=f(cosd(g("platform", "tilt_hi_deg"))),
            ee_tilt_certainty=f(g("platform", "tilt_certainty")),
            contact_lo=f(g("platform", "contact_lo")),
            contact_hi=f(g("platform", "contact_hi")),
            contact_certainty=f(g("platform", "contact_certainty")),
            half_size=jnp.asarray(self.half_size(effector), jnp.float32),
            **self._height(effector),
        )

    def _height(self, effector: str) -> dict[str, jax.Array]:
        spec = self.raw.get("effectors", {}).get(effector, {})
        band = spec.get("height_band")
        if band is None:
            # An unbounded band with certainty 1 gives (1, 0, 0): neutral under conjunction.
            band, cert = [-1e4, -1e4 + 1.0, 1e4 - 1.0, 1e4], 1.0
        else:
            cert = float(spec.get("height_certainty", 1.0))
        band = np.asarray(band, dtype=np.float64)
        if band.shape != (4,) or not np.all(np.isfinite(band)) or np.any(np.diff(band) < 0):
            raise ValueError(
                f"affordance parameters: effectors.{effector}.height_band must be 4 ascending lengths"
            )
        return {
            "height_band": jnp.asarray(band, jnp.float32),
            "height_certainty": jnp.asarray(cert, jnp.float32),
        }
