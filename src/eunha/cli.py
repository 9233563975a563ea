"""The ``eunha`` command line.

    eunha run PARAMS.yml [--output-dir DIR] [-P Section:key=value ...] [--restart] [--quiet] [--debug]
    eunha check PARAMS.yml [-P ...]          validate and print the resolved parameters; runs nothing
    eunha params --template                  print a documented template generated from the schema
    eunha ics PARAMS.yml [-o ICS.hdf5] [--plot PNG] [--gadget-velocities]
                                             write a problem's initial conditions to a file (cosmological:
                                             eunha.ics.cosmological; others: eunha.ics.problem_file)
    eunha glass OUTPUT.hdf5 --particles-per-side N [--seed S] [--plot PNG]
                                             glass pre-initial conditions (eunha.ics.glass)
    eunha analyse power SNAPSHOT [--grid N] [--assignment cic|tsc] [--species all,dm,gas] [--plot PNG]
                                             matter power spectra of a snapshot (eunha.analysis.power_command)
    eunha analyse ks SNAPSHOT [--patch-kpc 0.75] [--annuli-kpc E ... | --annulus-width 0.5] [--age-Myr 20]
                     [--sfr-from stars|gas] [--centre auto|com|X Y Z] [--align] [--plot PNG] [--output TXT]
    eunha analyse phase SNAPSHOT [--bins N] [--mu MU] [--plot PNG] [--output TXT]
    eunha analyse map SNAPSHOT [--quantity surface_density|temperature] [--projection face-on|edge-on|both]
                      [--width-kpc 30] [--pixels 256] [--species gas|stars] [--plot PNG] [--output NPZ|TXT]
                                             disc-galaxy Kennicutt-Schmidt relation, n_H-T diagram, SPH maps
                                             (eunha.analysis.disc_command)
    eunha cooling rates --nH N --T T --redshift z [--Z Z] [--shielded | --exposed] [--json]
    eunha cooling plot --output PNG [--redshift z --nH N --Z Z]
                                             CLOUDY cooling-table tools (eunha.cooling.commands)
    eunha data fetch [--dest DIR] [--base-url URL] [--files ...]
                                             download the cooling tables (eunha.cooling.fetch)

Bad input (malformed YAML, unknown keys, wrong types, out-of-range values, missing or invalid initial
conditions, an unwritable output directory) ends with a one-line message on stderr naming the file and the
key, and exit status 2, before any work is done.  ``--debug`` shows the Python traceback too.
"""

from __future__ import annotations

import argparse
import logging
import sys

__all__ = ["main"]

EXIT_USAGE = 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="eunha", description="EUNHA cosmological TreePM + SPH simulation code")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command")

    def common(sp):
        sp.add_argument("params", help="YAML parameter file")
        sp.add_argument("-P", dest="overrides", action="append", default=[], metavar="Section:key=value",
                        help="override one parameter (repeatable)")
        sp.add_argument("--debug", action="store_true", help="show Python tracebacks")

    r = sub.add_parser("run", help="run a simulation")
    common(r)
    r.add_argument("--output-dir", default=None, help="output directory (overrides Output.directory)")
    r.add_argument("--quiet", action="store_true", help="only warnings and errors")
    r.add_argument("--restart", action="store_true",
                   help="continue from the newest usable restart file (Restarts.directory, default OUTPUT/restart)")
    c = sub.add_parser("check", help="validate a parameter file and print the resolved parameters")
    common(c)
    t = sub.add_parser("params", help="parameter-file helpers")
    t.add_argument("--template", action="store_true", help="print a documented template")

    from .analysis.power_command import add_power_arguments
    from .ics.cosmological import add_ics_arguments
    from .ics.glass import add_glass_arguments

    ic = sub.add_parser("ics", help="write initial conditions to a file (cosmological: CAMB spectra, 2LPT; "
                        "or any built-in problem)")
    add_ics_arguments(ic)

    g = sub.add_parser("glass", help="make a glass pre-initial-condition file (White 1994)")
    add_glass_arguments(g)
    g.add_argument("--debug", action="store_true", help="show Python tracebacks")
    an = sub.add_parser("analyse", help="analysis of snapshots")
    an_sub = an.add_subparsers(dest="analysis")
    pw = an_sub.add_parser("power", help="matter power spectra P(k) of a snapshot")
    add_power_arguments(pw)
    pw.add_argument("--debug", action="store_true", help="show Python tracebacks")
    from .analysis.disc_command import add_ks_arguments, add_map_arguments, add_phase_arguments

    for name, add, text in (("ks", add_ks_arguments, ("Kennicutt-Schmidt relation of a disc snapshot "
                                                      "(face-on patches and annuli)")),
                            ("phase", add_phase_arguments, "mass-weighted n_H-T phase diagram of the gas"),
                            ("map", add_map_arguments, "face-on / edge-on SPH-kernel projected maps")):
        sp = an_sub.add_parser(name, help=text)
        add(sp)
        sp.add_argument("--debug", action="store_true", help="show Python tracebacks")

    from .cooling.commands import add_cooling_arguments, add_data_arguments

    add_cooling_arguments(sub.add_parser("cooling", help="CLOUDY cooling tables: rates at a point, Figure 1"))
    add_data_arguments(sub.add_parser("data", help="reference data: download the cooling tables"))
    return p


def _tool(args, fn) -> int:
    """Run a tool subcommand: its bad input (ValueError, OSError) becomes a one-line error, exit 2."""
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    try:
        return int(fn(args) or 0)
    except (ValueError, OSError) as exc:
        return _fail(str(exc), getattr(args, "debug", False))


def _print(text: str) -> int:
    """Write a tool's result to standard output (library code returns text; the CLI prints)."""
    if text:
        print(text)
    return 0


def _fail(msg: str, debug: bool, code: int = EXIT_USAGE) -> int:
    if debug:
        import traceback

        traceback.print_exc()
    # one line whatever the message holds (a path or a value with a newline in it)
    msg = " ".join(str(msg).splitlines())
    print(f"eunha: error: {msg}", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.version:
        from . import __version__

        print(f"eunha {__version__}")
        return 0
    if args.command is None:
        _parser().print_help()
        return EXIT_USAGE
    if args.command == "params":
        from .config import parameters_template

        if not args.template:
            print("eunha params: use --template", file=sys.stderr)
            return EXIT_USAGE
        sys.stdout.write(parameters_template())
        return 0
    if args.command == "ics":
        from .ics.cosmological import ics_command

        return _tool(args, ics_command)
    if args.command == "glass":
        from .ics.glass import glass_command

        return _tool(args, glass_command)
    if args.command == "analyse":
        if args.analysis == "power":
            from .analysis.power_command import power_command

            return _tool(args, power_command)
        if args.analysis in ("ks", "phase", "map"):
            from .analysis import disc_command

            return _tool(args, getattr(disc_command, f"{args.analysis}_command"))
        print("eunha analyse: use 'eunha analyse power|ks|phase|map SNAPSHOT'", file=sys.stderr)
        return EXIT_USAGE
    if args.command in ("cooling", "data"):
        from .cooling.commands import cooling_command, data_command

        command = cooling_command if args.command == "cooling" else data_command
        return _tool(args, lambda a: _print(command(a)))

    from .config import ConfigError, dump_parameters, load_parameters

    debug = args.debug
    try:
        params = load_parameters(args.params, args.overrides)
    except ConfigError as exc:
        return _fail(str(exc), debug)
    if args.command == "check":
        sys.stdout.write(dump_parameters(params))
        return 0

    logging.basicConfig(
        level=logging.WARNING if args.quiet else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s" if debug else "%(message)s",
        stream=sys.stderr,
    )
    from .ics import ICError
    from .io.snapshot import SnapshotError
    from .simulation import RunError, Simulation
    from .analysis.post_run import post_run

    try:
        sim = Simulation(params, args.output_dir, restart=args.restart)
    except (ICError, RunError, SnapshotError) as exc:
        return _fail(f"{args.params}: {exc}", debug)
    try:
        summary = sim.run()
    except (RunError, SnapshotError) as exc:
        return _fail(f"{args.params}: {exc}", debug, code=1 if sim.step_count > 0 else EXIT_USAGE)
    except KeyboardInterrupt:
        return _fail("interrupted", debug, code=130)
    if sim.stopped_by:
        where = f"; restart file {sim.restart_files[-1]}" if sim.restart_files else " (restarts are disabled)"
        print(f"eunha: stopped by {sim.stopped_by} at step {sim.step_count}{where}; continue with: eunha run "
              f"{args.params} --restart" + (f" --output-dir {args.output_dir}" if args.output_dir else ""),
              file=sys.stderr)
        return 0
    if params.Output.check_after_run:
        post_run(params, summary)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
