"""What is built in: ``python -m master cases`` (the built-in cases,
:func:`master.case.builtin_cases`) and ``python -m master lines [LINE] [--plot PNG]`` (the
built-in lines, or one line file described and its static shape drawn)."""

from __future__ import annotations

from pathlib import Path

from master.case import builtin_cases
from master.errors import CaseError
from master.files import check_output_file


def cases_arguments(parser) -> None:
    """``cases`` takes no options."""


def cases_main(args) -> int:
    cases = builtin_cases()
    width = max(len(n) for n in cases)
    for name, text in cases.items():
        print(f"{name:<{width}}  {text}")
    return 0


def lines_arguments(parser) -> None:
    parser.add_argument("line", nargs="?", help="a built-in line's name or a line file")
    parser.add_argument("--plot", metavar="PNG", help="draw the line's static shape into PNG")


#: the first bytes of every PNG file
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _check_plot(path: Path) -> None:
    """CaseError where ``lines --plot`` cannot write its PNG at ``path`` or would replace a
    file it should not: another file than a PNG, or a file of a run's folder (case.toml
    beside it: its results); checked before the line is read."""
    check_output_file(path, "--plot", ".png", magic=PNG_SIGNATURE)
    if path.is_file() and (path.parent / "case.toml").is_file():
        raise CaseError(
            f"--plot {str(path)!r} is in the output folder of a run (its case.toml is beside "
            "it): a run's files are not replaced; give another name or folder"
        )


def lines_main(args) -> int:
    from fmus.catenary.line import builtin_lines, read_line

    if not args.line:
        names = builtin_lines()
        width = max(len(n) for n in names)
        for name in names:
            line = read_line(name)
            print(
                f"{name:<{width}}  {len(line.spans)} spans, {line.length:g} m: {line.description}"
            )
        return 0
    if args.plot is not None:
        _check_plot(Path(args.plot))
    try:
        line = read_line(args.line)
    except ValueError as err:
        raise CaseError(str(err)) from None
    spans = line.span_lengths
    if args.plot is not None:
        from fmus.catenary import CatenaryParams
        from fmus.catenary.fixed import line_static
        from master.pictures.line import plot_line

        try:
            params = CatenaryParams(formulation="LS", line_file=str(args.line))
            if params.described_line is None:  # the periodic line's own spans
                params = params.with_changes(spans=len(line.spans))
            model = line_static(params)
        except ValueError as err:
            raise CaseError(f"line {line.name!r}: {err}") from None
        out = plot_line(model.geometry(), args.plot, line.name)
        print(f"{out}: the static line over its first four spans")
    print(f"{line.name}: {line.description}")
    print(
        f"{len(spans)} spans, {line.length:g} m (spans {min(spans):g}-{max(spans):g} m), "
        f"{sum(len(s.droppers) for s in line.spans)} droppers, "
        f"{sum(s.stitch_length > 0 for s in line.supports)} stitch wires, "
        f"{'periodic' if line.periodic else 'described support by support'}"
    )
    return 0
