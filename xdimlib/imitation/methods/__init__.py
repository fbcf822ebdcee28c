"""Method components (paper sections III–V, Fig. 3) and the registry that names them.

A method is a **head** (the imitation algorithm), a **feature extractor** and an optional **aligner**, written
``head+extractor[+aligner]``, e.g. ``airl+shaping+dann``:

* heads (``heads``): ``gail`` (eq. (1), state-only), ``airl`` (eq. (3)–(4)) and ``gwil`` (prior art, not
  adversarial: Gromov-Wasserstein rewards of whole episodes, on the ``raw`` extractor);
* extractors (``extractors``, ``gate``): ``shaping`` (one f_η shared by SE, SA and TA; TA's states shaped by eq.
  (8)), ``cca`` and ``ae`` (separate extractors fitted on time-aligned SA/TA pairs) and, beyond the paper,
  ``common`` (told the common dims), ``gate`` (shaping with a learned gate per dim, not told the layout),
  ``experts-stepwise-gate`` (the gate reading other bodies' experts), ``cca-aligned`` and ``cca-once``, ``raw``;
* aligners (``aligners``) pull SA's and TA's features together: ``dann`` (eq. (9)–(11)) and ``mmd``.

Adding a method costs one class and one line: subclass :class:`FeatureExtractor`, :class:`Head` or :class:`Aligner`
(or :class:`Gate` with a :class:`GateSpec`) and call :func:`register` on it. For the registration to reach a sweep's
spawned or cluster workers, put it in an importable module and name the module in ``XDIM_METHODS`` (comma-separated)
or as an entry point of the group ``xdimlib.methods`` (docs/adding-a-method.md).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import importlib
import os
from importlib.metadata import entry_points

from .aligners import Dann, Mmd
from .base import (
    AgentName,
    Aligner,
    Context,
    DiscConfig,
    FeatureExtractor,
    Features,
    Head,
    Normalizer,
    Sources,
    flat_states,
    grad_reverse,
    mlp,
)
from .extractors import CCA, AlignedCCA, Autoencoders, Common, FrozenCCA, Raw, Shaping, SharedExtractor
from .gate import Gate, GateSpec, LearnedGate, StepwiseGate
from .heads import Airl, Gail, Gwil

__all__ = ["ALIGNERS", "EXTRACTORS", "HEADS", "AgentName", "Aligner", "Context", "DiscConfig", "FeatureExtractor",
           "Features", "Gate", "GateSpec", "Head", "Method", "Normalizer", "SharedExtractor", "Sources", "adversarial",
           "flat_states", "grad_reverse", "method_label", "method_names", "mlp", "parse_method", "register"]

HEADS: dict[str, type[Head]] = {c.name: c for c in (Gail, Airl, Gwil)}
EXTRACTORS: dict[str, type[FeatureExtractor]] = {c.name: c for c in (
    Shaping, CCA, Autoencoders, Common, LearnedGate, StepwiseGate, AlignedCCA, FrozenCCA, Raw)}
ALIGNERS: dict[str, type[Aligner]] = {c.name: c for c in (Dann, Mmd)}

PLUGINS_VARIABLE = "XDIM_METHODS"
"""The environment variable naming modules (comma-separated) that register methods when imported."""
ENTRY_POINTS = "xdimlib.methods"
"""The entry-point group of installed packages whose modules register methods when imported."""


SETTING_TEXT = {
    "paper": "the paper's setting: SE's demonstrations, SA in SE's environment, TA's environment without reward, "
             "and each body's joint layout as state shaping needs it",
    "told": "told the common dims: which dims the bodies share",
    "several experts": "several experts: demonstrations of other bodies' reward-trained experts as well (the "
                       "paper's future work)",
}
"""The information settings a method can be given, from least to most (tables group their rows in this order)."""


@dataclasses.dataclass(frozen=True)
class Method:
    """The components a method string names."""

    head: type[Head]
    extractor: type[FeatureExtractor]
    aligner: type[Aligner] | None = None

    @property
    def name(self) -> str:
        return "+".join(c.name for c in (self.head, self.extractor, self.aligner) if c is not None)

    @property
    def paper(self) -> bool:
        return all(c.paper for c in (self.head, self.extractor, self.aligner) if c is not None)

    @property
    def setting(self) -> str:
        """The most its components are given (``SETTING_TEXT``'s order): 'paper', 'told' or 'several experts'."""
        return max((c.setting for c in (self.head, self.extractor, self.aligner) if c is not None),
                   key=list(SETTING_TEXT).index)

    def display(self, beyond_paper: bool = False) -> str:
        """The tables' and legends' name, e.g. 'AIRL+StateShaping+DANN', 'GAIL+common dims (beyond paper; told)';
        ``beyond_paper`` labels a paper method run with choices the paper does not make (its setting unchanged)."""
        text = self.extractor.label.format(head=self.head.label)
        if self.aligner is not None:
            text += f"+{self.aligner.label}"
        if self.setting != "paper":
            return f"{text} (beyond paper; {self.setting})"
        return text if self.paper and not beyond_paper else f"{text} (beyond paper)"

    @property
    def label(self) -> str:
        return self.display()

    def settings(self) -> dict[str, float]:
        """The components' constants that change results, e.g. {'gate.KEEP_PRICE': 0.05} (empty for most)."""
        return {f"{c.name}.{n}": v for c in (self.head, self.extractor, self.aligner) if c is not None
                for n, v in c.settings().items()}


def register(component: type[Head] | type[FeatureExtractor] | type[Aligner]) -> type:
    """Add a component to the registry under its ``name`` (usable as a class decorator); a name already taken by
    another class is refused."""
    table: dict = next(t for base, t in ((Head, HEADS), (FeatureExtractor, EXTRACTORS), (Aligner, ALIGNERS))
                       if issubclass(component, base))
    if table.get(component.name, component) is not component:
        raise ValueError(f"a method component named {component.name!r} is registered already: "
                         f"{table[component.name].__module__}.{table[component.name].__qualname__}")
    table[component.name] = component
    _names.cache_clear()
    _parse.cache_clear()
    return component


@functools.cache
def _load_plugins() -> None:
    """Import the modules ``XDIM_METHODS`` and the ``xdimlib.methods`` entry points name (once per process)."""
    for module in filter(None, (m.strip() for m in os.environ.get(PLUGINS_VARIABLE, "").split(","))):
        try:
            importlib.import_module(module)
        except ImportError as err:
            raise ImportError(f"{PLUGINS_VARIABLE} names {module!r}, which cannot be imported: {err}") from err
    for point in entry_points(group=ENTRY_POINTS):
        point.load()


def _fits(head: type[Head], extractor: type[FeatureExtractor]) -> bool:
    return ((head.extractors is None or extractor.name in head.extractors)
            and (extractor.heads is None or head.name in extractor.heads))


@functools.cache
def _names() -> tuple[str, ...]:
    pairs = [(h, e) for h, hc in HEADS.items() for e, ec in EXTRACTORS.items() if _fits(hc, ec)]
    return tuple([f"{h}+{e}" for h, e in pairs] + [
        f"{h}+{e}+{a}" for h, e in pairs if HEADS[h].adversarial and EXTRACTORS[e].shared
        and EXTRACTORS[e].settle_at is None for a in ALIGNERS])


def method_names() -> list[str]:
    """Every method the registry can build (aligners go with adversarial heads on shared extractors that keep SA to
    the end)."""
    _load_plugins()
    return list(_names())


def parse_method(text: str) -> Method:
    """'airl+shaping+dann' → Method(Airl, Shaping, Dann); a bad string gets the nearest known ones."""
    _load_plugins()
    return _parse(text) if isinstance(text, str) else _unknown(text)


@functools.cache
def _parse(text: str) -> Method:
    if text not in _names():
        _unknown(text)
    parts = text.split("+")
    return Method(HEADS[parts[0]], EXTRACTORS[parts[1]], ALIGNERS[parts[2]] if len(parts) == 3 else None)


def _unknown(text: object) -> Method:
    names = method_names()
    near = difflib.get_close_matches(str(text), names, n=3, cutoff=0.8)
    hint = f"did you mean {' or '.join(repr(n) for n in near)}? " if near else ""
    raise ValueError(f"unknown method {text!r}; {hint}a method is head+extractor[+aligner] with heads "
                     f"{', '.join(HEADS)}; extractors {', '.join(EXTRACTORS)}; aligners {', '.join(ALIGNERS)}")


def adversarial(text: str) -> bool:
    """Whether a method string's head trains a discriminator (True where the registry no longer knows it)."""
    try:
        return parse_method(text).head.adversarial
    except ValueError:
        return True


def method_setting(text: str) -> str:
    """The setting of a method string (``Method.setting``; 'paper' where the registry no longer knows it)."""
    try:
        return parse_method(text).setting
    except ValueError:
        return "paper"


def method_label(text: str, beyond_paper: bool = False) -> str:
    """The tables' name of a method string (the string itself if the registry no longer knows it)."""
    try:
        return parse_method(text).display(beyond_paper)
    except ValueError:
        return text
