"""Write docs/config.md, the reference of every config key, from chahan.config.FIELDS.

Run from the repository root: ``python tools/config_reference.py``; a test checks it is current.
"""

from pathlib import Path

from chahan.config import describe


def render() -> str:
    lines = ["# Config reference", "",
             "Every constant of the model, generated from `chahan/config.py` by `tools/config_reference.py`.",
             "Set them in a TOML file (`--config FILE`, sections as below) or one at a time "
             "(`--set key=value`); `chahan config` prints the effective values.", "",
             "| key | default | unit | allowed | meaning |", "|---|---|---|---|---|"]
    for key, default, unit, allowed, doc in describe():
        shown = repr(default).lower() if isinstance(default, bool) else (f"{default:.6g}" if isinstance(default, float) else repr(default))
        lines.append(f"| `{key}` | {shown} | {unit} | {allowed} | {doc.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    path = Path(__file__).resolve().parent.parent / "docs" / "config.md"
    path.parent.mkdir(exist_ok=True)
    path.write_text(render())
    print(f"wrote {path}")
