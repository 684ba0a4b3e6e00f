"""Command-line plumbing shared by every executable: configuration options and clean errors.

Every executable accepts

* ``--config FILE``      a JSON configuration (as printed by ``--print-config``),
* ``--set NAME=VALUE``   any configuration field, repeatable (booleans as true/false),
* ``--<field-name> VALUE`` the same for each field, e.g. ``--collar-length 20 --drag false``,
* ``--print-config``     print the JSON configuration it would use and exit.

Invalid input ends the program with exit status 2 and a one-line message naming the field,
never a traceback.
"""
from __future__ import annotations

import argparse
import atexit
import json
import os
import sys
from contextlib import contextmanager
from typing import Callable, Iterator, NoReturn, Sequence

from drillstring_sim.model.config import ModelConfig, apply_overrides, coerce_field, field_names, field_type

EXIT_USAGE = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("model configuration")
    group.add_argument("--config", metavar="FILE", help="JSON configuration file")
    group.add_argument("--set", metavar="NAME=VALUE", action="append", default=[],
                       help="override a configuration field (repeatable)")
    group.add_argument("--print-config", action="store_true",
                       help="print the configuration as JSON and exit")
    defaults = ModelConfig()
    for name in field_names():
        kind = field_type(name).__name__
        group.add_argument("--" + name.replace("_", "-"), dest="cfg_" + name, metavar=kind.upper(),
                           default=None, help=f"{name} (default {getattr(defaults, name)!r})")


def config_from_args(args: argparse.Namespace) -> ModelConfig:
    """The validated configuration: file, then --<field> options, then --set (last wins)."""
    cfg = ModelConfig()
    if args.config:
        with open(args.config, encoding="utf-8") as handle:
            cfg = ModelConfig.from_dict(json.load(handle))
    named = {name: coerce_field(name, getattr(args, "cfg_" + name)) for name in field_names()
             if getattr(args, "cfg_" + name) is not None}
    if named:
        cfg = cfg.replace(**named)
    return apply_overrides(cfg, args.set)


def run(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None = None) -> int:
    """Run ``main``: invalid input (ValueError/OSError) exits 2, a failed computation
    (RuntimeError, e.g. a diverging integration) exits 1, each with one line on stderr.
    An interrupted run (Ctrl-C, SIGTERM) of the process's own command line (``argv`` None)
    ends the process at once with status 130: see :func:`exit_interrupted`."""
    try:
        status = main(argv)
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except RuntimeError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        status = EXIT_INTERRUPTED
    if status == EXIT_INTERRUPTED and argv is None:
        exit_interrupted()
    return status


def exit_interrupted() -> NoReturn:
    """End the process with status 130 after an interrupt, within the 2 s the standard allows.

    The ``with`` blocks have closed their files and clusters by now; the exit handlers
    (``atexit``) still run and the streams are flushed.  What is skipped is the interpreter's
    teardown of numba, scipy and dask.distributed state, which alone takes 1-3 s on a loaded
    machine."""
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed pipe: nothing left to tell
            pass
    os._exit(EXIT_INTERRUPTED)


def run_executable(build_parser: Callable[[], argparse.ArgumentParser],
                   command: Callable[[argparse.Namespace, ModelConfig], int],
                   argv: Sequence[str] | None = None) -> int:
    """The common ``main`` of the executables: parse, build the validated configuration,
    answer ``--print-config``, else run ``command(args, cfg)`` under :func:`run`."""
    def _main(arguments: Sequence[str] | None) -> int:
        args = build_parser().parse_args(arguments)
        cfg = config_from_args(args)
        if args.print_config:
            print(cfg.to_json())
            return 0
        return command(args, cfg)
    return run(_main, argv)


def print_json(data) -> None:
    print(json_text(data))


def json_text(data) -> str:
    """``data`` as indented strict JSON (arrays as lists; a NaN raises)."""
    return json.dumps(data, indent=2, allow_nan=False, default=_json_default)


def _json_default(value):
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


@contextmanager
def progress_bar(total: int, unit: str = "point", quiet: bool = False) -> Iterator[Callable[..., None]]:
    """A tqdm bar on stderr (rate and ETA) for ``total`` items; yields ``advance(text="")`` to call
    once per finished item.  Silent with ``quiet`` or when stderr is not a terminal."""
    from tqdm import tqdm

    with tqdm(total=total, unit=unit, file=sys.stderr, disable=True if quiet else None,
              dynamic_ncols=True) as bar:
        def advance(text: str = "") -> None:
            if text:
                bar.set_postfix_str(text, refresh=False)
            bar.update(1)
        yield advance
