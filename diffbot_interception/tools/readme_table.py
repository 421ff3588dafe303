"""The README's parameter table, generated from the one spec table.

Column ``live``: the parameter can change while the nodes run (``runtime`` in the spec).

``python -m diffbot_interception.tools.readme_table`` prints it, ``... --write`` puts it
into README.md; a test checks that the README holds exactly this table and that the nodes
declare these parameters.
"""
import math
from pathlib import Path

from diffbot_interception.core.spec import SPECS

START, END = '<!-- params:start -->', '<!-- params:end -->'


def _default(spec) -> str:
    value = spec.default
    if spec.kind == 'float_array':
        return '[' + ', '.join(f'{v:g}' for v in value) + ']'
    if spec.kind == 'float':
        return 'NaN' if math.isnan(value) else f'{value:.6g}'
    if spec.kind == 'bool':
        return 'true' if value else 'false'
    return str(value)


def param_table() -> str:
    rows = ['| name | type | unit | default | range | live | meaning |',
            '| --- | --- | --- | --- | --- | --- | --- |']
    for s in SPECS:
        rng = (s.range_text() if s.kind != 'str' or s.choices else 'any').replace(' | ', ', ')
        live = 'yes' if s.runtime else 'no'
        rows.append(f'| `{s.name}` | {s.kind} | {s.unit} | {_default(s)} | {rng} | {live} | {s.description} |')
    return '\n'.join(rows)


def write_readme(path: Path) -> bool:
    """Replace the table between the README's markers; True if the file changed."""
    text = path.read_text()
    head, _, rest = text.partition(START)
    _, _, tail = rest.partition(END)
    new = f'{head}{START}\n{param_table()}\n{END}{tail}'
    path.write_text(new)
    return new != text


if __name__ == '__main__':
    import sys
    if sys.argv[1:] == ['--write']:
        readme = Path(__file__).resolve().parents[2] / 'README.md'
        print(f'{readme}: {"updated" if write_readme(readme) else "already current"}')
    else:
        print(param_table())
