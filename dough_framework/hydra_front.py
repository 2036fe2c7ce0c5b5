"""What ``dough run`` puts in front of Hydra: its help text, shell completion through
the ``dough`` command, and a command line Hydra can parse.

- ``dough run --help`` shows the app's own page (:func:`help_text`): every config
  group with its options and their one-line descriptions (plugins from their
  registry, presets from their file's first comment), the defaults, and the common
  overrides; stored as Hydra's ``hydra/help=dough``.
- Completion: ``eval "$(dough run -sc install=bash)"`` (zsh: the same after
  ``bashcompinit``; fish: ``dough run -sc install=fish | source``) registers the
  ``dough`` command; the shell then calls ``dough -sc query=bash`` with ``COMP_LINE``.
  :func:`completion_line` turns ``dough run <words>`` into the line Hydra completes;
  other words complete the subcommand names.
- Hydra's parser takes the overrides as one run of words: :func:`hydra_argv` puts the
  flags first, so ``dough run seed=1 --cfg job`` works with the overrides ``dough
  run`` adds.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path
from typing import Any, NoReturn

from hydra._internal.utils import get_args_parser
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep
from omegaconf import OmegaConf

from dough_framework.errors import ConfigError
from dough_framework.registry import KINDS

CONF_DIR = Path(str(files("dough_framework.conf")))
#: Config-group folders that are presets rather than plugins, and how they are used.
PRESET_GROUPS: dict[str, str] = {
    "material": "",
    "experiment": "a paper experiment as a sweep",
    "resolution": "add with +, e.g. +resolution=qvga",
    "contender": "experiment H's policies",
}
#: Schemas stored in a group for its presets to extend, not options to choose.
HIDDEN_OPTIONS = {("material", "base")}
COMMON_OVERRIDES: tuple[tuple[str, str], ...] = (
    ("seed=3 t_max=120 max_rolls=5", "the run's own settings"),
    ("start_point.neighbours=1", "a plugin's typed params"),
    ("+resolution=qvga", "a quick 320x240 camera"),
    ("+observers=rerun", "add an observer (observers=[..] replaces the list)"),
    ("experiment=A", "a paper experiment as a sweep (G: dough tactile)"),
    ("-m material=play_doh,plasticine seed=0,1", "any sweep, in parallel"),
    ("hydra.launcher.n_jobs=2", "workers of a local sweep"),
    ("hydra/launcher=ray_local", "on Ray; ray_cluster, slurm: docs/EXPERIMENTS.md"),
    ("--cfg job", "print the composed config, do not run"),
)


def _first_comment(path: Path) -> str:
    """The first comment line of a preset file (its one-line description)."""
    for line in path.read_text().splitlines():
        text = line.lstrip("# ").strip()
        if line.startswith("#") and text and not text.startswith("@package"):
            return text
    return ""


def _defaults() -> dict[str, str]:
    """Group -> default option(s) of ``conf/config.yaml``."""
    found: dict[str, str] = {}
    config = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "config.yaml"))
    assert isinstance(config, dict)
    for item in config.get("defaults", []):
        if isinstance(item, dict):
            for key, value in item.items():
                if not str(key).startswith("override ") and value is not None:
                    found[str(key)] = ",".join(value) if isinstance(value, list) else str(value)
    return found


def _presets(group: str) -> list[Path]:
    """The preset files of a config group that users choose from (sorted; the
    :data:`HIDDEN_OPTIONS` left out)."""
    found = sorted((CONF_DIR / group).glob("*.yaml"))
    return [f for f in found if (group, f.stem) not in HIDDEN_OPTIONS]


def _short(text: str, width: int = 72) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 3].rstrip() + "..."


def help_text(pm: Any) -> str:
    """The ``dough run --help`` page (Hydra's flags follow it)."""
    defaults = _defaults()
    lines = [
        "dough run: one run of the loop (capture, evaluate, plan, roll) on the rig the",
        "config names, or a sweep of runs with -m. Everything after `run` is a Hydra",
        "override (group=option, key=value).",
        "",
        "== Config groups (group=option; * the default) ==",
    ]
    groups: list[tuple[str, str, list[tuple[str, str]]]] = []
    for kind, group in KINDS.items():
        entries = [(e.name, e.description) for e in pm.registry(kind).entries()]
        groups.append((group, "", entries))
    for group, note in PRESET_GROUPS.items():
        options = [(f.stem, _first_comment(f).removeprefix(f"{f.stem}: ")) for f in _presets(group)]
        groups.append((group, note, options))
    for group, note, options in groups:
        chosen = set(defaults.get(group, "").split(","))
        lines.append(f"{group}:" + (f" ({note})" if note else ""))
        for name, description in options:
            if (group, name) in HIDDEN_OPTIONS:
                continue
            mark = "*" if name in chosen else " "
            lines.append(f"  {mark} {name:16s} {_short(description)}".rstrip())
    lines += ["", "== Common overrides =="]
    lines += [f"  {example:42s} {what}" for example, what in COMMON_OVERRIDES]
    lines += [
        "",
        "Every key: `dough run --cfg job`; a group's options: `dough run group=<TAB>`",
        '(completion: eval "$(dough run -sc install=bash)"). Docs: README.md,',
        "docs/ARCHITECTURE.md (config keys), docs/EXPERIMENTS.md (sweeps, launchers).",
        "",
        "== Flags ==",
        "$FLAGS_HELP",
    ]
    return "\n".join(line.replace("$", "$$") if line != "$FLAGS_HELP" else line for line in lines)


def help_node(pm: Any) -> dict[str, str]:
    """The ``hydra/help=dough`` config (Hydra's HelpConf fields)."""
    return {"app_name": "dough run", "header": "", "footer": "", "template": help_text(pm)}


def _refuse(message: str) -> NoReturn:
    raise ValueError(message)


def hydra_argv(args: list[str], internal: list[str]) -> list[str]:
    """``args`` (``dough run``'s own) with ``internal`` overrides added, flags first and
    the overrides in one run, as Hydra's parser needs them; unparsable ``args`` stay as
    they are (Hydra reports them)."""
    parser = get_args_parser()
    parser.error = _refuse  # type: ignore[method-assign]  # Hydra reports it, once
    try:
        parsed = parser.parse_intermixed_args(args)
    except (ValueError, TypeError):
        return [*internal, *args]
    overrides = list(parsed.overrides)
    flags, pending = [], list(overrides)
    for word in args:
        if pending and word == pending[0]:
            pending.pop(0)
        else:
            flags.append(word)
    return [*flags, *internal, *overrides]


def hidden_removed(candidates: str) -> str:
    """Hydra's completion candidates (space- or newline-separated) without the
    :data:`HIDDEN_OPTIONS`."""
    hidden = {f"{group}={name}" for group, name in HIDDEN_OPTIONS}
    sep = "\n" if "\n" in candidates.strip() else " "
    kept = [c for c in candidates.split() if c.lstrip("+~") not in hidden]
    return sep.join(kept)


def refuse_hidden(choices: Mapping[str, Any]) -> None:
    """Raise ConfigError when the run's config-group ``choices`` pick one of the
    :data:`HIDDEN_OPTIONS` (``material=base`` is the schema the presets extend: its
    defaults are no calibrated material, and it would be labelled Play-Doh)."""
    for group, name in sorted(HIDDEN_OPTIONS):
        if choices.get(group) == name:
            presets = [f.stem for f in _presets(group)]
            raise ConfigError(
                f"{group}={name} is the schema the {group} presets extend, not a {group}: "
                f"pick one of {', '.join(presets)}, or write your own "
                f"conf/{group}/<name>.yaml that starts with `defaults: [{name}, _self_]`"
            )


def _names(value: Any) -> list[str]:
    """The option names in an override's value: a name, a list, a sweep of them."""
    if isinstance(value, str):
        return [value]
    if isinstance(value, (list, tuple)):
        return [n for item in value for n in _names(item)]
    return _names(value.list) if isinstance(value, ChoiceSweep) else []


def refuse_unknown_observers(overrides: list[str], known: list[str]) -> None:
    """Raise ConfigError naming an observer of ``observers=[..]`` or ``+observers=x``
    that no plugin registers: for a list group, Hydra's own message names no options.
    Overrides that do not parse are left to Hydra, which reports them."""
    lines = [o for o in overrides if o.split("=", 1)[0].lstrip("+~") == "observers"]
    try:
        parsed = OverridesParser.create().parse_overrides(lines)
    except Exception:  # a syntax error: Hydra's message says where
        return
    for override in parsed:
        for name in _names(override.value()):
            if name not in known:
                raise ConfigError(
                    f"unknown observer {name!r}; available: {', '.join(sorted(known))} "
                    "(observers=[a,b] replaces the list, +observers=x adds one)"
                )


def completion_line(line: str, commands: list[str]) -> tuple[str | None, list[str]]:
    """For the shell's ``COMP_LINE`` of ``dough ...``: the line Hydra completes (``dough
    run <words>`` without ``run``) or None, with the subcommand names to offer then."""
    words = line.split()
    new_word = line.endswith(" ")
    if len(words) >= 2 and words[1] == "run" and (len(words) > 2 or new_word):
        return words[0] + line.split("run", 1)[1], []
    if len(words) == 1 and new_word:
        return None, commands
    if len(words) == 2 and not new_word:
        return None, [c for c in commands if c.startswith(words[1])]
    return None, []  # a subcommand's own arguments: the shell's file completion
