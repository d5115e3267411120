"""Assign taxel ids to fused pads: modules found, named from the layout, checked against a
prior when there is one.

Where layout and prior disagree the layout wins (it is this robot's wiring, and the observed
arrangement of the pads agrees with it), and every disagreement is reported. A module the
layout growth did not reach takes the prior's id when the prior has one free for it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from skincal.identify.grow import MATCH_M as GROW_MATCH_M
from skincal.identify.grow import grow_from_layout
from skincal.identify.layout_match import LayoutMatch, match_layout
from skincal.identify.modules import ObservedModule, find_modules
from skincal.identify.prior import PriorRegistration, register_to_prior
from skincal.model.layout import SkinLayout
from skincal.model.module_geometry import PADS_PER_MODULE, TRIANGLE_10PAD
from skincal.model.skin_model import SkinModel

PRIOR_MODULE_M = 6e-3  # an observed module takes the prior module whose centre is this close


@dataclass(frozen=True)
class ModuleIdentity:
    """How observed module ``index`` was named: ``module_id`` (-1: not identified),
    ``labelling`` index into its labellings, ``method`` 'layout' | 'layout+prior' | 'prior' |
    'unidentified', ``confidence`` in [0, 1], ``note`` what disagreed."""

    index: int
    module_id: int
    labelling: int
    method: str
    confidence: float
    note: str = ""
    overruled: bool = False  # the layout's turn contradicted the module's own thermal pads


@dataclass(frozen=True)
class Identification:
    """``modules`` found; ``identities`` one per module; ``pad_ids`` (N,) int taxel id of every
    fused pad (-1: none); ``layout`` the layout match; ``prior`` the prior registration (None
    without a prior); ``findings`` disagreements and doubts, one line each."""

    modules: list[ObservedModule]
    identities: list[ModuleIdentity]
    pad_ids: np.ndarray
    layout: LayoutMatch
    prior: PriorRegistration | None
    findings: tuple[str, ...]

    @property
    def n_identified(self) -> int:
        return sum(i.module_id >= 0 for i in self.identities)

    @property
    def n_consistent(self) -> int:
        """Identified modules whose own pads agree with the layout's turn."""
        return sum(i.module_id >= 0 and not i.overruled for i in self.identities)

    def scaled(self, factor: float) -> Identification:
        """The modules' frames in the fused frame made ``factor`` times larger about its
        origin (the fused pads ``scaled`` with them); ids and labellings stay. The prior's
        registration, found before, is left as it was found."""
        return replace(self, modules=[m.scaled(factor) for m in self.modules])

    def T_ref_module(self, index: int) -> np.ndarray:
        identity = self.identities[index]
        return self.modules[index].labellings[identity.labelling].T_ref_module

    def pad_of(self, index: int) -> np.ndarray:
        return self.modules[index].labellings[self.identities[index].labelling].pad_of


def _turn_deg(T_a: np.ndarray, T_b: np.ndarray) -> float:
    x = T_a[:3, :3].T @ T_b[:3, 0]
    return float(np.degrees(np.arctan2(x[1], x[0])))


def _prior_suggestions(modules, prior: SkinModel, T_prior_ref):
    """Per observed module: (prior module id or -1, the labelling nearest the prior's module
    frame). A labelling's frame is scored by its centre's distance to the prior module's (in
    ``PRIOR_MODULE_M``) plus its turn from the prior's (in 60 degrees): the turned labellings
    share a centre, the shifted ones (``modules.lattice_placements``) a turn."""
    ids = np.full(len(modules), -1)
    labelling = np.zeros(len(modules), int)
    placed = list(prior.placements.values())
    if not placed:
        return ids, labelling
    centres = np.array([p.T_frame_module[:3, 3] for p in placed])
    for k, module in enumerate(modules):
        best = np.inf
        for v, (T, _, _) in enumerate(module.labellings):
            T_prior_module = T_prior_ref @ T
            d = np.linalg.norm(centres - T_prior_module[:3, 3], axis=1)
            j = int(np.argmin(d))
            if d[j] > PRIOR_MODULE_M:
                continue
            turn = abs(_turn_deg(placed[j].T_frame_module, T_prior_module))
            cost = d[j] / PRIOR_MODULE_M + turn / 60.0
            if cost < best:
                best, ids[k], labelling[k] = cost, placed[j].module_id, v
    return ids, labelling


MIN_PATCH = 3  # modules a separate growth must name, and its lead over the runner-up


def _separate_patch(modules, layout: SkinLayout, match, preferred) -> dict:
    """Observed module index -> (id, labelling) for modules the main growth did not reach,
    named by a growth of their own over the layout modules still free (a layout may draw
    the skin of one link as patches apart), when it is unique by ``MIN_PATCH`` modules."""
    from dataclasses import replace

    left = [k for k in range(len(modules)) if match.module_ids[k] < 0]
    if len(left) < MIN_PATCH:
        return {}
    used = {int(m) for m in match.module_ids if m >= 0}
    free = replace(layout, sensors=tuple(s for s in layout.sensors if s.module_id not in used))
    sub = match_layout(
        [modules[k] for k in left],
        free,
        preferred=None if preferred is None else preferred[left],
    )
    if sub.score < MIN_PATCH or sub.score - sub.runner_up < MIN_PATCH:
        return {}
    return {
        k: (int(sub.module_ids[j]), int(sub.variant[j]))
        for j, k in enumerate(left)
        if sub.module_ids[j] >= 0
    }


def layout_geometry(layout: SkinLayout):
    """The module geometry most of the layout's modules have (10-pad when it has none)."""
    names = [s.geometry.name for s in layout.modules]
    if not names:
        return TRIANGLE_10PAD
    common = max(names, key=names.count)
    return next(s.geometry for s in layout.modules if s.geometry.name == common)


def _register_prior(modules, points, kind, prior: SkinModel | None, findings: list[str]):
    """The prior registration (None without a prior) and, per observed module, the prior's
    suggestion: (M,) module id (-1: none) and (M,) labelling index. Appends why a prior was
    not used to ``findings``."""
    registration = None
    prior_ids = np.full(len(modules), -1)
    prior_labelling = np.zeros(len(modules), int)
    if prior is not None:
        registration = register_to_prior(modules, points, kind, prior)
        if registration:
            prior_ids, prior_labelling = _prior_suggestions(
                modules, prior, registration.T_prior_ref
            )
        else:
            findings.append(f"prior not used: {registration.reason}")
    return registration, prior_ids, prior_labelling


def _layout_identity(
    k: int, module, layout_id: int, variant: int, margin: float, prior_id, prior_labelling
) -> ModuleIdentity:
    """Observed module ``k`` named ``layout_id`` by the layout growth: its method, confidence
    and note from how the prior's suggestion and the module's own thermal pads agree."""
    note = ""
    overruled = variant > 0 and module.labellings[variant].score < module.score - 0.5
    method, confidence = "layout", float(np.clip(0.5 + margin, 0.5, 0.95))
    if prior_id == layout_id:
        method, confidence = "layout+prior", 1.0
        if prior_labelling != variant:
            T_prior = module.labellings[prior_labelling].T_ref_module
            T_chosen = module.labellings[variant].T_ref_module
            turn = round(_turn_deg(T_prior, T_chosen)) % 360
            note = f"turned by {turn} degrees against the prior"
    elif prior_id >= 0:
        note = f"the prior has module {prior_id} here; the layout says {layout_id}"
        confidence = min(confidence, 0.8)
    if overruled:
        note = (note + "; " if note else "") + "pad labels from the layout's turn"
        confidence *= 0.8
    return ModuleIdentity(k, layout_id, variant, method, confidence, note, overruled)


def _name_modules(
    modules, match, margin: float, patch: dict, prior_ids, prior_labelling, findings: list[str]
) -> list[ModuleIdentity]:
    """One identity per observed module: from the layout growth, else the separate patch, else
    the prior's id when still free, else unidentified. Notes go to ``findings``."""
    identities: list[ModuleIdentity] = []
    used: set[int] = set()
    used.update(int(m) for m in match.module_ids if m >= 0)
    for k, module in enumerate(modules):
        layout_id, variant = int(match.module_ids[k]), int(match.variant[k])
        if layout_id >= 0:
            identities.append(
                _layout_identity(
                    k, module, layout_id, variant, margin, prior_ids[k], prior_labelling[k]
                )
            )
        elif k in patch:
            module_id, labelling = patch[k]
            used.add(module_id)
            identities.append(
                ModuleIdentity(
                    k,
                    module_id,
                    labelling,
                    "layout (separate patch)",
                    0.6,
                    "named by a second growth: the layout draws it apart from the rest",
                )
            )
        elif prior_ids[k] >= 0 and int(prior_ids[k]) not in used:
            used.add(int(prior_ids[k]))
            identities.append(
                ModuleIdentity(
                    k,
                    int(prior_ids[k]),
                    int(prior_labelling[k]),
                    "prior",
                    0.6,
                    "named by the prior only (the layout growth did not reach it)",
                )
            )
        else:
            identities.append(ModuleIdentity(k, -1, 0, "unidentified", 0.0, "not identified"))
        if identities[-1].note and identities[-1].module_id >= 0:
            findings.append(f"module {identities[-1].module_id}: {identities[-1].note}")
    return identities


def _place_from_neighbours(points, kind, layout: SkinLayout, modules, identities):
    """Modules the finder missed or grouped wrongly, placed from identified neighbours: they
    replace the unidentified modules whose pads they claim. Returns (modules, identities)."""
    placed = {
        i.module_id: modules[i.index].labellings[i.labelling]
        for i in identities
        if i.module_id >= 0
    }
    owner = np.zeros(len(points), bool)
    for labelling in placed.values():
        owner[labelling.pad_of[labelling.pad_of >= 0]] = True
    added = grow_from_layout(points, kind, layout, placed, owner)
    if not added:
        return modules, identities
    claimed = np.zeros(len(points), bool)
    for module in added.values():
        claimed[module.pad_of[module.pad_of >= 0]] = True
    kept = [
        i
        for i in identities
        if i.module_id >= 0
        or not claimed[modules[i.index].pad_of[modules[i.index].pad_of >= 0]].any()
    ]
    identities = []
    new_modules = []
    for i in kept:
        identities.append(replace(i, index=len(new_modules)))  # all else as it was
        new_modules.append(modules[i.index])
    for module_id, module in sorted(added.items()):
        identities.append(
            ModuleIdentity(len(new_modules), module_id, 0, "layout (placed from neighbours)", 0.7)
        )
        new_modules.append(module)
    return new_modules, identities


def _weak_modules_from_neighbours(points, kind, layout: SkinLayout, modules, identities):
    """Identified modules whose own pads allow other labellings (no thermal pad seen, not
    every taxel: ``modules.lattice_placements``) placed again from their identified
    neighbours through the layout (``grow.grow_from_layout``, on the fused pads no other
    module holds), and relabelled so where that placement differs. One stray pad among a
    few can shift such a module's own fit by a pitch and leave the right labelling out of
    its alternatives (the twin's copper right lower leg, adapted, seed 5500003: module 20
    from 4 of its pads and a false one, 4 taxels under wrong ids); its neighbours, seen
    whole, place it from the layout. Returns (modules, identities)."""
    from skincal.model.module_geometry import PadKind

    geometry = layout_geometry(layout)
    all_taxels = sum(k is PadKind.TAXEL for k in geometry.kinds)
    modules, identities = list(modules), list(identities)
    for row, identity in enumerate(identities):
        module = modules[identity.index]
        if identity.module_id < 0 or module.n_thermal or module.n_taxels >= all_taxels:
            continue
        others = {
            i.module_id: modules[i.index].labellings[i.labelling]
            for i in identities
            if i.module_id >= 0 and i.module_id != identity.module_id
        }
        owner = np.zeros(len(points), bool)
        for labelling in others.values():
            owner[labelling.pad_of[labelling.pad_of >= 0]] = True
        # placed from identified modules only, not from modules placed in the same growth
        ids = set(others) | {identity.module_id}
        around = replace(layout, sensors=tuple(x for x in layout.sensors if x.module_id in ids))
        # no thermal pad either way: the neighbour's prediction is trusted within the match
        # (it puts the module's pads a lattice step from where its own labelling does), if it
        # holds all the module's own pads but one
        grown = grow_from_layout(points, kind, around, others, owner, tight_m=GROW_MATCH_M)
        grown = grown.get(identity.module_id)
        if grown is None or grown.n_taxels < module.n_taxels - 1:
            continue
        if np.array_equal(grown.pad_of, module.labellings[identity.labelling].pad_of):
            continue
        modules[identity.index] = grown
        identities[row] = replace(
            identity,
            labelling=0,
            method="layout (placed from neighbours)",
            confidence=min(identity.confidence, 0.7),
            note="placed again from its neighbours: its own pads allowed other labellings",
        )
    return modules, identities


def _pad_ids(n_points: int, modules, identities) -> np.ndarray:
    """(N,) int taxel id of every fused pad (-1: in no identified module)."""
    pad_ids = np.full(n_points, -1)
    for identity in identities:
        if identity.module_id < 0:
            continue
        pad_of = modules[identity.index].labellings[identity.labelling].pad_of
        seen = np.flatnonzero(pad_of >= 0)
        pad_ids[pad_of[seen]] = identity.module_id * PADS_PER_MODULE + seen
    return pad_ids


def identify(
    points: np.ndarray,
    normals: np.ndarray,
    kind: np.ndarray,
    layout: SkinLayout,
    prior: SkinModel | None = None,
) -> Identification:
    """Identify fused pads ``points`` (N, 3) metres, ``normals`` (N, 3), ``kind`` (N,)."""
    modules = find_modules(points, normals, kind, layout_geometry(layout))
    findings: list[str] = []
    registration, prior_ids, prior_labelling = _register_prior(
        modules, points, kind, prior, findings
    )
    match = match_layout(modules, layout, preferred=prior_ids if registration else None)
    if match and not match.unique and not registration:
        findings.append(
            f"the layout fits the modules seen in more than one way ({match.score:g} vs "
            f"{match.runner_up:g} modules): give a prior (--prior) to decide"
        )
    margin = (match.score - match.runner_up) / max(match.score, 1.0)
    patch = _separate_patch(modules, layout, match, prior_ids if registration else None)
    identities = _name_modules(modules, match, margin, patch, prior_ids, prior_labelling, findings)
    modules, identities = _place_from_neighbours(points, kind, layout, modules, identities)
    modules, identities = _weak_modules_from_neighbours(points, kind, layout, modules, identities)
    unidentified = sum(i.module_id < 0 for i in identities)
    if unidentified:
        findings.append(
            f"{unidentified} module(s) seen but not identified: their pads are left out"
        )
    pad_ids = _pad_ids(len(points), modules, identities)
    return Identification(modules, identities, pad_ids, match, registration, tuple(findings))


def module_frames_in(identification: Identification, T_target_ref: np.ndarray) -> dict:
    """Module id -> ``T_target_module`` (4, 4) of every identified module."""
    frames = {}
    for identity in identification.identities:
        if identity.module_id >= 0:
            frames[identity.module_id] = T_target_ref @ identification.T_ref_module(identity.index)
    return frames


__all__ = ["Identification", "ModuleIdentity", "identify", "module_frames_in"]
