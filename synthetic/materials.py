"""Appearance: procedural albedo, Lambertian lighting with a sun and ambient light, backgrounds.

Shading (Lambertian, one directional light with hard shadows, per-view exposure e_v):
    c(x) = clamp(e_v · a(x) · (k_a + k_s · max(0, n·l_v) · V(x, l_v)), 0, 1)
where a is the albedo, k_a the ambient term, k_s the sun intensity, l_v the direction towards the
sun in view v, and V ∈ {0, 1} the visibility of the sun (a shadow ray, see synthetic/render.py).
Per-view exposure and sun jitter imitate the illumination changes between airborne captures that
MegaSurf names as a source of the shape-radiance ambiguity; they apply to training views only, so
held-out views stay comparable for PSNR.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import torch
from pydantic import Field

from schema import (
    AS_TUPLE,
    Count,
    NonNegative,
    Positive,
    StrictModel,
    Unit,
    tag_field,
    tagged_union,
)

__all__ = ["MATERIALS", "BACKGROUNDS", "ConstantMaterial", "CheckerMaterial", "NoiseMaterial"]
__all__ += ["ConstantBackground", "SkyBackground", "Sun", "Variation", "Lights", "view_lighting"]
__all__ += ["AnyMaterial", "AnyBackground"]

RGB = Annotated[tuple[Unit, Unit, Unit], AS_TUPLE]  # each channel in [0, 1]


class ConstantMaterial(StrictModel):
    """Uniform albedo: a deliberately textureless region."""

    type: Literal["constant"] = tag_field("constant", "the material type")
    color: RGB = Field(description="albedo RGB in [0, 1]")

    def albedo(self, p: torch.Tensor, seed: int) -> torch.Tensor:  # [P, 3] -> [P, 3]
        return torch.as_tensor(self.color, dtype=p.dtype, device=p.device).expand(p.shape[0], 3)


class CheckerMaterial(StrictModel):
    """3-D checkerboard: colour a where floor(x/s) + floor(y/s) + floor(z/s) is even, else b."""

    type: Literal["checker"] = tag_field("checker", "the material type")
    color_a: RGB = Field(description="first albedo RGB")
    color_b: RGB = Field(description="second albedo RGB")
    size: Positive = Field(0.2, description="cell edge length (world units)")

    def albedo(self, p: torch.Tensor, seed: int) -> torch.Tensor:
        parity = torch.floor(p / self.size).sum(dim=-1).remainder(2.0)  # [P], 0 or 1
        a = torch.as_tensor(self.color_a, dtype=p.dtype, device=p.device)
        b = torch.as_tensor(self.color_b, dtype=p.dtype, device=p.device)
        return torch.where(parity[:, None] < 0.5, a, b)


class NoiseMaterial(StrictModel):
    """Smooth seeded 3-D noise: a sum of random plane waves over octaves, per channel.

    n_c(x) = Σ_k Σ_j 2^-k sin(2^k f (u_ckj · x) + φ_ckj) / Z, with random unit u and phase φ from
    the scene seed (plus `seed`), Z normalising to [-1, 1]; a(x) = clamp(color + amp · n(x), 0, 1).
    """

    type: Literal["noise"] = tag_field("noise", "the material type")
    color: RGB = Field(description="mean albedo RGB")
    amplitude: NonNegative = Field(0.3, description="half range of the variation around color")
    frequency: Positive = Field(8.0, description="base angular frequency (radians per world unit)")
    octaves: Count = Field(3, description="number of octaves (frequency doubles each)")
    seed: int = Field(0, description="offset added to the scene seed for this material")

    def albedo(self, p: torch.Tensor, seed: int) -> torch.Tensor:
        waves = 3  # plane waves per octave and channel: enough to avoid visible stripes
        gen = torch.Generator().manual_seed(int(seed) * 7919 + self.seed)
        n_terms = 3 * self.octaves * waves
        u = torch.randn(n_terms, 3, generator=gen, dtype=torch.float64)
        u = u / u.norm(dim=-1, keepdim=True)
        phase = torch.rand(n_terms, generator=gen, dtype=torch.float64) * 2 * math.pi
        octave = torch.arange(self.octaves, dtype=torch.float64).repeat_interleave(waves).repeat(3)
        freq = self.frequency * 2.0**octave  # [T]
        weight = 0.5**octave
        u, phase, freq, weight = (t.to(p.device, p.dtype) for t in (u, phase, freq, weight))
        s = torch.sin((p @ u.T) * freq + phase) * weight  # [P, T]
        noise = s.reshape(p.shape[0], 3, -1).sum(dim=-1) / weight[: len(weight) // 3].sum()
        base = torch.as_tensor(self.color, dtype=p.dtype, device=p.device)
        return (base + self.amplitude * noise).clamp(0.0, 1.0)


AnyMaterial = tagged_union((ConstantMaterial, CheckerMaterial, NoiseMaterial), "type")
MATERIALS: dict[str, type[StrictModel]] = {
    "constant": ConstantMaterial,
    "checker": CheckerMaterial,
    "noise": NoiseMaterial,
}


class ConstantBackground(StrictModel):
    """One colour in every direction."""

    type: Literal["constant"] = tag_field("constant", "the background type")
    color: RGB = Field((1.0, 1.0, 1.0), description="background RGB")

    def radiance(self, d: torch.Tensor) -> torch.Tensor:  # [P, 3] directions -> [P, 3]
        return torch.as_tensor(self.color, dtype=d.dtype, device=d.device).expand(d.shape[0], 3)


class SkyBackground(StrictModel):
    """Gradient by ray direction: horizon → zenith for d_z >= 0, horizon → ground below.

    c(d) = horizon + (zenith - horizon) sqrt(d_z) if d_z >= 0, else horizon + (ground - horizon)
    sqrt(-d_z).
    """

    type: Literal["sky"] = tag_field("sky", "the background type")
    zenith: RGB = Field((0.35, 0.55, 0.9), description="sky colour straight up")
    horizon: RGB = Field((0.85, 0.9, 0.95), description="sky colour at the horizon")
    ground: RGB = Field((0.4, 0.37, 0.33), description="colour straight down")

    def radiance(self, d: torch.Tensor) -> torch.Tensor:
        def rgb(c: RGB) -> torch.Tensor:
            return torch.as_tensor(c, dtype=d.dtype, device=d.device)

        z = d[:, 2:3]
        up = rgb(self.horizon) + (rgb(self.zenith) - rgb(self.horizon)) * z.clamp(min=0).sqrt()
        down = rgb(self.horizon) + (rgb(self.ground) - rgb(self.horizon)) * (-z).clamp(min=0).sqrt()
        return torch.where(z >= 0, up, down)


AnyBackground = tagged_union((ConstantBackground, SkyBackground), "type")
BACKGROUNDS: dict[str, type[StrictModel]] = {"constant": ConstantBackground, "sky": SkyBackground}


class Sun(StrictModel):
    """The directional light."""

    azimuth_deg: float = Field(45.0, description="sun azimuth, degrees from +x towards +y")
    elevation_deg: Annotated[float, Field(ge=-90, le=90)] = Field(
        50.0, description="sun elevation above the xy plane, degrees"
    )
    intensity: NonNegative = Field(0.75, description="sun intensity k_s")
    shadows: bool = Field(True, description="trace hard shadows towards the sun")

    def direction(self) -> tuple[float, float, float]:
        """Unit vector from the surface towards the sun (z up)."""
        az, el = math.radians(self.azimuth_deg), math.radians(self.elevation_deg)
        return (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))


class Variation(StrictModel):
    """Seeded per-training-view illumination changes (airborne conditions, MegaSurf)."""

    exposure_std: NonNegative = Field(
        0.0, description="std of log exposure per training view (0: none)"
    )
    sun_jitter_deg: NonNegative = Field(
        0.0, description="std of the sun direction jitter per training view"
    )


class Lights(StrictModel):
    """Ambient light and one sun, with seeded per-view changes."""

    ambient: NonNegative = Field(0.3, description="ambient term k_a")
    sun: Sun = Field(Sun(), description="the directional light")
    variation: Variation = Field(Variation(), description="per-view exposure / sun changes")


def view_lighting(
    lights: Lights, n_train: int, n_test: int, seed: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-view exposure [N] and sun direction [N, 3] (float64); training views first.

    Training view v: e_v = exp(σ ξ_v), l_v = l rotated by an angle ~ N(0, jitter) about a random
    axis ⟂ l. Test views: e = 1, l unchanged.
    """
    gen = torch.Generator().manual_seed(int(seed) * 104729 + 17)
    n = n_train + n_test
    sigma = lights.variation.exposure_std
    xi = torch.randn(n_train, generator=gen, dtype=torch.float64)
    exposure = torch.ones(n, dtype=torch.float64)
    exposure[:n_train] = torch.exp(sigma * xi)
    l0 = torch.tensor(lights.sun.direction(), dtype=torch.float64)
    dirs = l0.repeat(n, 1)
    jitter = math.radians(lights.variation.sun_jitter_deg)
    if jitter > 0 and n_train > 0:
        axis = torch.randn(n_train, 3, generator=gen, dtype=torch.float64)
        axis = torch.linalg.cross(axis, l0.expand_as(axis))
        axis = axis / axis.norm(dim=-1, keepdim=True).clamp(min=1e-12)
        ang = jitter * torch.randn(n_train, 1, generator=gen, dtype=torch.float64)
        dirs[:n_train] = l0 * torch.cos(ang) + torch.linalg.cross(
            axis, l0.expand_as(axis)
        ) * torch.sin(ang)
    return exposure, dirs
