"""``topo-nao bench``: the performance figures, their table on stdout and their JSON."""

from __future__ import annotations

import sys

from topo_nao.errors import EXIT_ABORTED, EXIT_SUCCESS, OutputError, one_line


def bench(args) -> int:
    from topo_nao.bench import format_table, run_bench
    from topo_nao.app.outputs import check_out_dir

    if args.json is not None:  # before minutes of timing: the path must be writable
        if args.json.is_dir():
            raise OutputError(one_line(f"{args.json}: --json: is a directory; name a file"))
        check_out_dir(args.json.parent, "--json")
    if args.plot is not None:
        if args.plot.is_dir():
            raise OutputError(one_line(f"{args.plot}: --plot: is a directory; name a file"))
        check_out_dir(args.plot.parent, "--plot")
    result = run_bench(quick=args.quick, json_path=args.json, plot_path=args.plot)
    print(format_table(result))
    m = result["machine"]
    print(f"\n{result['command']} on {m['cpu']} ({m['cores']} cores), {result['date']}, {result['wall_s']:.0f} s; "
          f"load average at start {m['load_average_at_start']}, process CPU/wall {m['process_cpu_over_wall']}")
    errors = [name for name, sec in result["sections"].items() if isinstance(sec, dict) and "error" in sec]
    for name in errors:
        print(f"topo-nao bench: section {name} failed: {result['sections'][name]['error']}", file=sys.stderr)
    if args.json:
        print(f"json: {args.json}")
    return EXIT_ABORTED if errors else EXIT_SUCCESS
