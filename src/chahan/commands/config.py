"""``chahan config``: print the effective config as TOML that ``--config`` reads back."""

from chahan.commands.common import add_config_options, config_from_args


def register(sub) -> None:
    p = sub.add_parser("config", help="print the effective config as TOML (readable by --config)",
                       description=__doc__)
    add_config_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    print(config_from_args(args).to_toml(), end="")
    return 0
