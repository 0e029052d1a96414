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
from dataclasses import dataclass

import torch

from synthetic.schema import at_least, non_negative, param, positive, unit_interval

__all__ = ["MATERIALS", "BACKGROUNDS", "ConstantMaterial", "CheckerMaterial", "NoiseMaterial"]
__all__ += ["ConstantBackground", "SkyBackground", "Sun", "Variation", "Lights", "view_lighting"]

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class ConstantMaterial:
    """Uniform albedo: a deliberately textureless region."""

    color: RGB = param("albedo RGB in [0, 1]", check=unit_interval)

    def albedo(self, p: torch.Tensor, seed: int) -> torch.Tensor:  # [P, 3] -> [P, 3]
        return torch.as_tensor(self.color, dtype=p.dtype, device=p.device).expand(p.shape[0], 3)


@dataclass(frozen=True)
class CheckerMaterial:
    """3-D checkerboard: colour a where floor(x/s) + floor(y/s) + floor(z/s) is even, else b."""

    color_a: RGB = param("first albedo RGB", check=unit_interval)
    color_b: RGB = param("second albedo RGB", check=unit_interval)
    size: float = param("cell edge length (world units)", 0.2, positive)

    def albedo(self, p: torch.Tensor, seed: int) -> torch.Tensor:
        parity = torch.floor(p / self.size).sum(dim=-1).remainder(2.0)  # [P], 0 or 1
        a = torch.as_tensor(self.color_a, dtype=p.dtype, device=p.device)
        b = torch.as_tensor(self.color_b, dtype=p.dtype, device=p.device)
        return torch.where(parity[:, None] < 0.5, a, b)


@dataclass(frozen=True)
class NoiseMaterial:
    """Smooth seeded 3-D noise: a sum of random plane waves over octaves, per channel.

    n_c(x) = Σ_k Σ_j 2^-k sin(2^k f (u_ckj · x) + φ_ckj) / Z, with random unit u and phase φ from
    the scene seed (plus `seed`), Z normalising to [-1, 1]; a(x) = clamp(color + amp · n(x), 0, 1).
    """

    color: RGB = param("mean albedo RGB", check=unit_interval)
    amplitude: float = param("half range of the variation around color", 0.3, non_negative)
    frequency: float = param("base angular frequency (radians per world unit)", 8.0, positive)
    octaves: int = param("number of octaves (frequency doubles each)", 3, at_least(1))
    seed: int = param("offset added to the scene seed for this material", 0)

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


MATERIALS: dict[str, type] = {
    "constant": ConstantMaterial,
    "checker": CheckerMaterial,
    "noise": NoiseMaterial,
}


@dataclass(frozen=True)
class ConstantBackground:
    color: RGB = param("background RGB", (1.0, 1.0, 1.0), unit_interval)

    def radiance(self, d: torch.Tensor) -> torch.Tensor:  # [P, 3] directions -> [P, 3]
        return torch.as_tensor(self.color, dtype=d.dtype, device=d.device).expand(d.shape[0], 3)


@dataclass(frozen=True)
class SkyBackground:
    """Gradient by ray direction: horizon → zenith for d_z >= 0, horizon → ground below.

    c(d) = horizon + (zenith - horizon) sqrt(d_z) if d_z >= 0, else horizon + (ground - horizon)
    sqrt(-d_z).
    """

    zenith: RGB = param("sky colour straight up", (0.35, 0.55, 0.9), unit_interval)
    horizon: RGB = param("sky colour at the horizon", (0.85, 0.9, 0.95), unit_interval)
    ground: RGB = param("colour straight down", (0.4, 0.37, 0.33), unit_interval)

    def radiance(self, d: torch.Tensor) -> torch.Tensor:
        def rgb(c: RGB) -> torch.Tensor:
            return torch.as_tensor(c, dtype=d.dtype, device=d.device)

        z = d[:, 2:3]
        up = rgb(self.horizon) + (rgb(self.zenith) - rgb(self.horizon)) * z.clamp(min=0).sqrt()
        down = rgb(self.horizon) + (rgb(self.ground) - rgb(self.horizon)) * (-z).clamp(min=0).sqrt()
        return torch.where(z >= 0, up, down)


BACKGROUNDS: dict[str, type] = {"constant": ConstantBackground, "sky": SkyBackground}


@dataclass(frozen=True)
class Sun:
    azimuth_deg: float = param("sun azimuth, degrees from +x towards +y", 45.0)
    elevation_deg: float = param("sun elevation above the xy plane, degrees", 50.0)
    intensity: float = param("sun intensity k_s", 0.75, non_negative)
    shadows: bool = param("trace hard shadows towards the sun", True)

    def direction(self) -> tuple[float, float, float]:
        """Unit vector from the surface towards the sun (z up)."""
        az, el = math.radians(self.azimuth_deg), math.radians(self.elevation_deg)
        return (math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el))


@dataclass(frozen=True)
class Variation:
    """Seeded per-training-view illumination changes (airborne conditions, MegaSurf)."""

    exposure_std: float = param(
        "std of log exposure per training view (0: none)", 0.0, non_negative
    )
    sun_jitter_deg: float = param(
        "std of the sun direction jitter per training view", 0.0, non_negative
    )


@dataclass(frozen=True)
class Lights:
    ambient: float = param("ambient term k_a", 0.3, non_negative)
    sun: Sun = param("the directional light", Sun())
    variation: Variation = param("per-view exposure / sun changes", Variation())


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
