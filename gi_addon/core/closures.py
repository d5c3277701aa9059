"""Shader closures once their inputs are numbers, and how they become the renderer's `Material`:
the bpy-free half of material export (`gi_addon.export.materials` reads the sockets and images).
Cycles' rule for inputs that are not finite; the dielectric Fresnel helpers and the Principled
BSDF's lobes from its evaluated inputs (Cycles `svm_node_closure_bsdf`); the `Closure` arithmetic
of Mix and Add Shader; and the packing of a closure into Lambert + at most `MAX_LOBES` GGX lobes +
emission, the approximations it makes returned as notes. Texture convention for
`SpecularLobe.texture`: with FRESNEL_F82 the image multiplies `param_a` (F0, the base colour);
with every other Fresnel mode it multiplies `weight`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np

from ..scene import (FRESNEL_DIELECTRIC, FRESNEL_F82, MAX_LOBES, CoatLayer, Material, RefractionLobe,
                     SpecularLayer, SpecularLobe)
from . import layering
from .color import luminance
# The float32 limit. Blender stores an infinity typed into a field (or set from Python) as
# ±FLT_MAX (checked in bpy 5.0.1), so a socket holding it is read as the infinity it stands for.
FLT_MAX = float(np.finfo(np.float32).max)


# --- inputs that are not finite -----------------------------------------------------------------
# Cycles renders finite pixels from NaN and infinite inputs: its film replaces every non-finite
# component of a sample's contribution by 0 (`ensure_finite` in `film_clamp_light`), and its
# clamps of factors send NaN to 0. Measured in Cycles 5.0.1: a NaN red channel of an emission,
# background or base colour renders red 0 with green and blue kept; a NaN strength, or a strength
# of FLT_MAX, renders black; a NaN mix factor renders the first shader, a NaN roughness
# roughness 0. So a non-finite component reads as 0, and a factor clamps as Cycles clamps it.

def finite(values) -> tuple[np.ndarray, bool]:
    """`values` (float64) with every NaN, ±inf and ±FLT_MAX component set to 0, and whether any
    was (see the rule above)."""
    values = np.array(values, np.float64)
    bad = ~np.isfinite(values) | (np.abs(values) >= FLT_MAX)
    if np.any(bad):
        values[bad] = 0.0
        return values, True
    return values, False


def saturate(value: float) -> tuple[float, bool]:
    """`value` clamped into [0, 1] as Cycles' `saturatef` clamps a factor (NaN → 0, +inf → 1),
    and whether it was not finite."""
    value = float(value)
    if np.isnan(value):
        return 0.0, True
    return float(np.clip(value, 0.0, 1.0)), not np.isfinite(value)


# --- dielectric Fresnel -------------------------------------------------------------------------

def f0_from_ior(ior: float) -> float:
    """Normal-incidence reflectance of a dielectric (Cycles `F0_from_ior`)."""
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def ior_from_f0(f0: float) -> float:
    """Inverse of `f0_from_ior`, with Cycles' clamp of F0 to [0, 0.99] (`ior_from_F0`)."""
    sqrt_f0 = np.sqrt(np.clip(f0, 0.0, 0.99))
    return float((1.0 + sqrt_f0) / (1.0 - sqrt_f0))


def principled_specular_ior(ior: float, specular_ior_level: float) -> float:
    """The IOR the Principled BSDF's dielectric layer really uses.

    Cycles (svm_node_closure_bsdf, "Apply IOR adjustment"): F0 = F0_from_ior(ior) scaled by
    2·level, turned back into an IOR; level 0.5 leaves the IOR input untouched, level 0 turns the
    specular layer off (IOR 1), level 1 doubles F0. An IOR below 1 stays below 1.
    """
    ior = max(float(ior), 1e-5)
    level = max(float(specular_ior_level), 0.0)
    if level == 0.5:
        return ior
    eta = ior_from_f0(f0_from_ior(ior) * 2.0 * level)
    if ior < 1.0:
        eta = 1.0 / eta
    return eta


# --- closures -----------------------------------------------------------------------------------

@dataclass
class Closure:
    """A shader's reflectance before it is packed into a `Material` (sums of weighted terms)."""
    diffuse: list[tuple[np.ndarray, int]] = field(default_factory=list)   # (rgb, texture)
    lobes: list[SpecularLobe] = field(default_factory=list)
    emission: list[tuple[np.ndarray, int]] = field(default_factory=list)  # (radiance rgb, texture)
    holdout: float = 0.0          # weight of Holdout closures: that much of the pixel is a hole
    layers: list = field(default_factory=list)   # per diffuse term: its SpecularLayer or None
    normal: int = -1              # the shading normal's node program (Bump, Normal Map), -1 none
    transparent: list[tuple[np.ndarray, int]] = field(default_factory=list)  # Transparent BSDF
                                  # terms (rgb, texture): what the surface lets through
    coats: list = field(default_factory=list)    # the CoatLayers of its Principled BSDFs
    coated: list = field(default_factory=list)   # per diffuse term: whether it lies under the coat
    emission_coated: list = field(default_factory=list)   # the same per emission term
    refractions: list = field(default_factory=list)       # RefractionLobes (glass)

    def diffuse_layers(self) -> list:
        return self.layers + [None] * (len(self.diffuse) - len(self.layers))

    def diffuse_coated(self) -> list:
        return self.coated + [False] * (len(self.diffuse) - len(self.coated))

    def emissions_coated(self) -> list:
        return self.emission_coated + [False] * (len(self.emission) - len(self.emission_coated))

    def _keeping(self, **terms) -> Closure:
        """This closure with `terms` replaced, its layering, coats and flags kept."""
        kept = dict(diffuse=self.diffuse, lobes=self.lobes, emission=self.emission,
                    holdout=self.holdout, layers=self.diffuse_layers(), normal=self.normal,
                    transparent=self.transparent, coats=list(self.coats),
                    coated=self.diffuse_coated(), emission_coated=self.emissions_coated(),
                    refractions=list(self.refractions))
        return Closure(**{**kept, **terms})

    def scaled(self, factor: float) -> Closure:
        return self._keeping(
            diffuse=[(rgb * factor, tex) for rgb, tex in self.diffuse],
            lobes=[_weighted(l, factor) for l in self.lobes],
            emission=[(rgb * factor, tex) for rgb, tex in self.emission],
            holdout=self.holdout * factor,
            transparent=[(rgb * factor, tex) for rgb, tex in self.transparent],
            refractions=[_refraction_weighted(r, factor) for r in self.refractions])

    def scaled_by_texture(self, factor: int, invert: bool, patterns, mean: float) -> Closure:
        """This closure weighted per shading sample by program `factor` (1 − factor with invert:
        a Mix Shader's textured factor); the holdout by the factor's `mean` (already inverted)."""
        lobes = []
        for l in self.lobes:
            lobe = l.copy()
            lobe.weight_texture = patterns.product(lobe.weight_texture, factor, invert)
            lobes.append(lobe)
        return self._keeping(
            diffuse=[(rgb, patterns.product(tex, factor, invert)) for rgb, tex in self.diffuse],
            lobes=lobes,
            emission=[(rgb, patterns.product(tex, factor, invert)) for rgb, tex in self.emission],
            holdout=self.holdout * mean,
            transparent=[(rgb, patterns.product(tex, factor, invert)) for rgb, tex in self.transparent],
            refractions=[_refraction_weighted(r, mean) for r in self.refractions])

    def plus(self, other: Closure) -> Closure:
        # One shading normal a material: the first shader's that has one.
        return Closure(self.diffuse + other.diffuse, self.lobes + other.lobes,
                       self.emission + other.emission, self.holdout + other.holdout,
                       self.diffuse_layers() + other.diffuse_layers(),
                       self.normal if self.normal >= 0 else other.normal,
                       self.transparent + other.transparent, self.coats + other.coats,
                       self.diffuse_coated() + other.diffuse_coated(),
                       self.emissions_coated() + other.emissions_coated(),
                       self.refractions + other.refractions)


def _refraction_weighted(r: RefractionLobe, factor: float) -> RefractionLobe:
    return RefractionLobe(r.weight * factor, r.ior, r.roughness, r.tint, r.reflection_tint, r.f0, r.coated)


def glass_closure(color: np.ndarray, ior: float, roughness: float, multiscatter: bool,
                  reflection: bool = True) -> Closure:
    """A Glass BSDF (or, without `reflection`, a Refraction BSDF): Cycles' generalized Schlick
    of negative exponent at the IOR, F0 = F0(η) and F90 = 1, its colour tinting the reflection
    and each refraction."""
    eta = max(float(ior), 1e-5)
    rough = float(np.clip(roughness, 0.0, 1.0))
    color = np.maximum(np.asarray(color, np.float64), 0.0)
    f0 = np.full(3, f0_from_ior(eta))
    closure = Closure(refractions=[RefractionLobe(np.ones(3), eta, rough, color, color if reflection else np.zeros(3), f0)])
    if reflection and eta != 1.0:
        closure.lobes.append(SpecularLobe(
            weight=color, roughness=rough, fresnel_mode=FRESNEL_DIELECTRIC, param_a=np.full(3, eta),
            param_b=f0, multiscatter=np.clip(color * layering.fresnel_dielectric_fss(eta), 0.0, 1.0)
            if multiscatter else None))
    return closure


def _weighted(lobe: SpecularLobe, factor: float) -> SpecularLobe:
    out = lobe.copy()
    out.weight = out.weight * factor
    return out


@dataclass
class PrincipledInputs:
    """The Principled BSDF inputs that shape its lobes, evaluated to finite numbers (colours RGB,
    textures as image indices, -1 none)."""
    base_color: np.ndarray
    metallic: float = 0.0
    roughness: float = 0.5
    ior: float = 1.5
    specular_ior_level: float = 0.5
    specular_tint: np.ndarray = field(default_factory=lambda: np.ones(3))
    transmission: float = 0.0
    emission_color: np.ndarray = field(default_factory=lambda: np.zeros(3))
    emission_strength: float = 0.0
    base_texture: int = -1
    emission_texture: int = -1
    multiscatter: bool = True     # the distribution: Multiscatter GGX (Blender's default) or GGX
    metallic_texture: int = -1    # a program of the metallic factor (`metallic` its average)
    roughness_texture: int = -1   # a program of the roughness (`roughness` its average)
    base_texture_f0: int | None = None  # the base colour's texture clamped into [0, 1], for a
                                  # metal's F0 (None: base_texture)
    patterns: object = None       # the scene's PatternTable, for products with metallic_texture
    coat_weight: float = 0.0      # Coat Weight (≥ 0, not clamped above: Cycles does not)
    coat_roughness: float = 0.03
    coat_ior: float = 1.5
    coat_tint: np.ndarray = field(default_factory=lambda: np.ones(3))


def principled_closure(inputs: PrincipledInputs) -> Closure:
    """Coat, emission, metallic F82-tint lobe, dielectric specular lobe and diffuse base of a
    Principled BSDF, weighted as Cycles weights them (the coat over everything else; metallic,
    then transmission, take their share; the diffuse under the specular layer, which takes its
    albedo towards the viewer: core/layering.py)."""
    base = np.maximum(inputs.base_color, 0.0)
    metallic = float(np.clip(inputs.metallic, 0.0, 1.0))
    roughness = float(np.clip(inputs.roughness, 0.0, 1.0))
    tint = np.maximum(inputs.specular_tint, 0.0)
    transmission = float(np.clip(inputs.transmission, 0.0, 1.0))
    closure = Closure()
    coat_weight = max(float(inputs.coat_weight), 0.0)
    coated = coat_weight > 0.0
    if coated:
        # Cycles: always energy-compensated, Fss the dielectric average at the coat's IOR.
        coat = CoatLayer(weight=coat_weight, ior=max(float(inputs.coat_ior), 1.0),
                         roughness=float(np.clip(inputs.coat_roughness, 0.0, 1.0)),
                         tint=np.maximum(np.asarray(inputs.coat_tint, np.float64), 0.0))
        closure.coats.append(coat)
        if coat.ior > 1.0:
            closure.lobes.append(SpecularLobe(
                weight=np.full(3, coat_weight), roughness=coat.roughness,
                fresnel_mode=FRESNEL_DIELECTRIC, param_a=np.full(3, coat.ior),
                param_b=np.full(3, f0_from_ior(coat.ior)),
                multiscatter=np.full(3, layering.fresnel_dielectric_fss(coat.ior))))
    if inputs.emission_strength != 0.0 and np.any(inputs.emission_color != 0.0):
        closure.emission.append((inputs.emission_color * inputs.emission_strength,
                                 inputs.emission_texture))
        closure.emission_coated.append(coated)
    # A metallic map weighs the metal lobe by it and what lies under by 1 − it, per sample.
    mapped = inputs.metallic_texture >= 0 and inputs.patterns is not None
    metal_share, other_share = (1.0, 1.0) if mapped else (metallic, 1.0 - metallic)
    metal_map = inputs.metallic_texture if mapped else -1
    under_map = inputs.patterns.product(-1, inputs.metallic_texture, True) if mapped else -1
    if metallic > 0.0 or mapped:
        # Cycles: F82-tint lobe, F0 = clamped base colour, F82 tint = min(specular tint, 1).
        f0, edge = np.minimum(base, 1.0), np.minimum(tint, 1.0)
        closure.lobes.append(SpecularLobe(
            weight=np.full(3, metal_share), roughness=roughness, fresnel_mode=FRESNEL_F82,
            param_a=f0, param_b=edge,
            texture=inputs.base_texture if inputs.base_texture_f0 is None else inputs.base_texture_f0,
            multiscatter=layering.f82_fss(f0, layering.f82_b_from_tint(f0, edge)) if inputs.multiscatter else None,
            weight_texture=metal_map, roughness_texture=inputs.roughness_texture, coated=coated))
    if transmission > 0.0:
        # Cycles: one glass closure of weight transmission × W at the IOR itself, F0 = F0(IOR) ·
        # tint, √(base colour) on each refraction; its reflection like the specular layer's.
        share = other_share * transmission
        ior = max(float(inputs.ior), 1e-5)
        f0t = f0_from_ior(ior) * tint
        closure.refractions.append(RefractionLobe(
            np.full(3, share), ior, roughness, np.sqrt(np.minimum(base, 1.0)), np.ones(3), f0t, coated))
        if ior != 1.0:
            closure.lobes.append(SpecularLobe(
                weight=np.full(3, share), roughness=roughness, fresnel_mode=FRESNEL_DIELECTRIC,
                param_a=np.full(3, ior), param_b=f0t,
                multiscatter=layering.dielectric_fss(np.clip(f0t, 0.0, 1.0), ior) if inputs.multiscatter else None,
                weight_texture=under_map, roughness_texture=inputs.roughness_texture, coated=coated))
    dielectric = other_share * (1.0 - transmission)
    eta = principled_specular_ior(inputs.ior, inputs.specular_ior_level)
    if dielectric > 0.0 and eta != 1.0:
        # Cycles scales F0 (not F90 = 1) by the tint: the lobe's Fresnel blends from F0 · tint.
        closure.lobes.append(SpecularLobe(
            weight=np.full(3, dielectric), roughness=roughness, fresnel_mode=FRESNEL_DIELECTRIC,
            param_a=np.full(3, eta), param_b=f0_from_ior(eta) * tint,
            multiscatter=layering.dielectric_fss(np.clip(f0_from_ior(eta) * tint, 0.0, 1.0), eta)
            if inputs.multiscatter else None,
            weight_texture=under_map, roughness_texture=inputs.roughness_texture, coated=coated))
    if dielectric > 0.0:
        texture = inputs.patterns.product(inputs.base_texture, inputs.metallic_texture, True) \
            if mapped else inputs.base_texture
        closure.diffuse.append((base * dielectric, texture))
        closure.coated.append(coated)
        closure.layers.append(SpecularLayer(
            f0=np.clip(f0_from_ior(eta) * tint, 0.0, 1.0), ior=eta, roughness=roughness,
            multiscatter=inputs.multiscatter) if eta != 1.0 else None)
    return closure


# --- packing into a Material --------------------------------------------------------------------

def merge_terms(terms, images, what: str) -> tuple[np.ndarray, int, str | None]:
    """Sum of rgb × texture terms as one rgb × texture, and a note if that was approximate.

    Terms on one image (or none) sum exactly, and so do terms on several where `images` has a
    `patterns` table (a node program sums them: core/patterns.py weighted_sum). Otherwise the
    strongest image is kept and the sum scaled so that the average colour is right. `images`
    gives `mean_color(index)` (RGB) and `name(index)` of the exported textures (the exporter's
    image table).
    """
    if not terms:
        return np.zeros(3), -1, None
    textures = {tex for _, tex in terms if tex >= 0}
    if not textures:
        return sum(rgb for rgb, _ in terms), -1, None
    if len(textures) == 1 and all(tex >= 0 for _, tex in terms):
        return sum(rgb for rgb, _ in terms), textures.pop(), None
    patterns = getattr(images, "patterns", None)
    if patterns is not None:
        return np.ones(3), patterns.weighted_sum(terms), None
    strength = {t: sum(luminance(rgb * images.mean_color(t)) for rgb, tex in terms if tex == t)
                for t in textures}
    kept = max(strength, key=strength.get)
    mean_kept = np.maximum(images.mean_color(kept), 1e-6)
    average = sum(rgb * (images.mean_color(tex) if tex >= 0 else 1.0) for rgb, tex in terms)
    note = (f"{what}: constant and textured (or two textured) terms summed; image "
            f"'{images.name(kept)}' kept, scaled to the average colour")
    return average / mean_kept, kept, note


def merge_layers(closure: Closure) -> tuple[SpecularLayer | None, str | None]:
    """The one specular layer a Material's diffuse keeps: the diffuse terms' own if they share
    one (or have none), else the strongest term's, with a note."""
    terms = [(luminance(rgb), layer) for (rgb, _), layer in zip(closure.diffuse, closure.diffuse_layers())
             if luminance(rgb) > 0.0]
    if not terms:
        return None, None
    layers = [layer for _, layer in terms]
    first = layers[0]

    def same(a, b):
        return (a is None and b is None) or (a is not None and b is not None and np.allclose(a.f0, b.f0)
                                             and a.ior == b.ior and a.roughness == b.roughness
                                             and a.multiscatter == b.multiscatter)
    if all(same(first, layer) for layer in layers):
        return first, None
    kept = max(terms, key=lambda t: t[0])[1]
    return kept, ("diffuse terms under different specular layers (Principled BSDFs mixed): the "
                  "strongest term's layering kept for all")


def merge_coats(closure: Closure) -> tuple[CoatLayer | None, bool, bool, str | None]:
    """(the one coat a Material keeps, whether its diffuse and its emission lie under it, a
    note): the closure's coat if its BSDFs share one, else the strongest, with a note; a merged
    diffuse or emission lies under it if its strongest term does."""
    def strongest_coated(terms, flags) -> bool:
        lit = [(luminance(rgb), flag) for (rgb, _), flag in zip(terms, flags) if luminance(rgb) > 0.0]
        return bool(max(lit, key=lambda t: t[0])[1]) if lit else False
    if not closure.coats:
        return None, False, False, None
    coat = max(closure.coats, key=lambda c: c.weight)
    note = None
    if any(c.weight != coat.weight or c.ior != coat.ior or c.roughness != coat.roughness
           or not np.allclose(c.tint, coat.tint) for c in closure.coats):
        note = "Principled BSDFs of different coats mixed: the strongest coat kept for all"
    diffuse, emission = closure.diffuse_coated(), closure.emissions_coated()
    if len({f for (rgb, _), f in zip(closure.diffuse, diffuse) if luminance(rgb) > 0.0}) > 1 and note is None:
        note = "coated and uncoated diffuse terms mixed: the strongest term's coat kept for all"
    return (coat, strongest_coated(closure.diffuse, diffuse),
            strongest_coated(closure.emission, emission), note)


def merge_refractions(refractions: list) -> tuple[RefractionLobe | None, str | None]:
    """The one refraction a Material keeps: their sum if they share IOR, roughness and tints,
    else the strongest with the others' weight added, with a note."""
    live = [r for r in refractions if np.any(r.weight > 0.0)]
    if not live:
        return None, None
    kept = max(live, key=lambda r: luminance(r.weight))
    total = sum(r.weight for r in live)
    same = all(r.ior == kept.ior and r.roughness == kept.roughness and np.allclose(r.tint, kept.tint)
               and np.allclose(r.f0, kept.f0) for r in live)
    out = RefractionLobe(total, kept.ior, kept.roughness, kept.tint, kept.reflection_tint, kept.f0, kept.coated)
    return out, None if same else "glass shaders of different IORs, roughnesses or colours mixed: the strongest one's kept"


def merge_lobes(lobes: list[SpecularLobe]) -> tuple[list[SpecularLobe], str | None]:
    """At most MAX_LOBES lobes: equal lobes summed, then the weakest folded into the kept lobe
    most like them (same Fresnel first, roughness averaged by weight); a note if any were."""
    merged: list[SpecularLobe] = []
    for lobe in lobes:
        if not np.any(lobe.weight > 0.0):
            continue
        for other in merged:
            if (other.fresnel_mode == lobe.fresnel_mode and other.texture == lobe.texture
                    and other.weight_texture == lobe.weight_texture
                    and other.roughness_texture == lobe.roughness_texture
                    and other.coated == lobe.coated
                    and np.allclose(other.param_a, lobe.param_a)
                    and np.allclose(other.param_b, lobe.param_b)
                    and abs(other.roughness - lobe.roughness) < 1e-6):
                other.weight = other.weight + lobe.weight
                break
        else:
            merged.append(lobe)
    if len(merged) <= MAX_LOBES:
        return merged, None
    merged.sort(key=lambda l: -luminance(l.weight))
    kept, dropped = merged[:MAX_LOBES], merged[MAX_LOBES:]
    for lobe in dropped:
        target = next((k for k in kept if k.fresnel_mode == lobe.fresnel_mode), kept[-1])
        total = luminance(target.weight) + luminance(lobe.weight)
        if total > 0:
            target.roughness = float((target.roughness * luminance(target.weight) +
                                      lobe.roughness * luminance(lobe.weight)) / total)
        target.weight = target.weight + lobe.weight
    return kept, f"{len(merged)} specular lobes merged into {MAX_LOBES}"


def _hashed_opacity(closure: Closure, patterns) -> tuple[Closure, int]:
    """(the closure's visible terms, its opacity's program): a surface seen through as much as its
    Transparent terms weigh (their luminance) keeps that share of its samples (hashed in the
    G-buffer and the shadow maps), so a kept sample shows the other terms divided by the
    opacity (a Principled BSDF of Alpha 0.35 shows its whole BSDF on 35 % of the samples)."""
    opacity = patterns.opacity(closure.transparent)
    visible = closure._keeping()
    if all(tex < 0 for _, tex in closure.transparent):
        seen = 1.0 - luminance(sum(rgb for rgb, _ in closure.transparent))
        out = visible.scaled(1.0 / seen) if seen > 0.0 else visible
        out.transparent = closure.transparent
        return out, opacity
    out = visible.scaled_by_texture(patterns.reciprocal(opacity), False, patterns, 1.0)
    out.transparent = closure.transparent
    return out, opacity


def material_from_closure(name: str, closure: Closure, images) -> tuple[Material, list[str]]:
    """The `Material` a closure packs into, and the notes on what packing approximated
    (`images` as for `merge_terms`)."""
    notes: list[str] = []
    material = Material(name=name)
    if closure.transparent and getattr(images, "patterns", None) is not None:
        closure, material.opacity_texture = _hashed_opacity(closure, images.patterns)
        if any(np.ptp(rgb) > 1e-6 for rgb, _ in closure.transparent):
            notes.append("a coloured Transparent BSDF lets through its luminance, uncoloured")
    elif closure.transparent:
        notes.append("transparency left out (no node programs to carry it)")
    material.diffuse_color, material.diffuse_texture, note = merge_terms(
        closure.diffuse, images, "diffuse")
    notes += [note] if note else []
    material.diffuse_layer, note = merge_layers(closure)
    notes += [note] if note else []
    material.coat, material.diffuse_coated, material.emission_coated, note = merge_coats(closure)
    notes += [note] if note else []
    emission, emission_tex, note = merge_terms(closure.emission, images, "emission")
    notes += [note] if note else []
    if emission_tex >= 0:
        # Seen as the image it is; as a light (mesh lights, light paths) its average colour.
        notes.append("textured emission lights the scene with its average colour")
        material.emission_texture, material.emission_factor = emission_tex, emission
        emission = emission * images.mean_color(emission_tex)
    material.emission = emission
    # Cycles clamps the holdout weight to [0, 1] (a pixel is at most all hole).
    material.holdout = float(np.clip(closure.holdout, 0.0, 1.0))
    material.normal_texture = closure.normal
    material.refraction, note = merge_refractions(closure.refractions)
    notes += [note] if note else []
    material.lobes, note = merge_lobes(closure.lobes)
    notes += [note] if note else []
    # Finite inputs can still multiply past the float32 range (colour × strength); Cycles' film
    # drops such components, and so does this.
    overflowed = []
    material.diffuse_color, bad = finite(material.diffuse_color)
    overflowed += ["diffuse colour"] if bad else []
    material.emission, bad = finite(material.emission)
    material.emission_factor, bad_factor = finite(material.emission_factor)
    overflowed += ["emission"] if bad or bad_factor else []
    for lobe in material.lobes:
        lobe.weight, bad = finite(lobe.weight)
        overflowed += ["specular weight"] if bad else []
    if overflowed:
        notes.append(f"{', '.join(sorted(set(overflowed)))} past the float range: read as 0 "
                     "where it overflows, as Cycles renders it")
    return material, notes
