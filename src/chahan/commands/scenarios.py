"""``chahan scenarios``: list the built-in input scenarios."""

from chahan.traces import scenario, scenario_names


def register(sub) -> None:
    p = sub.add_parser("scenarios", help="list the built-in scenarios", description=__doc__)
    p.set_defaults(func=run)


def run(args) -> int:
    for name in scenario_names():
        trace = scenario(name)
        print(f"{name:16s} {trace.duration:5.1f} s  {trace.header.get('description', '')}")
    return 0
