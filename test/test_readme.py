"""README.md's reference tables and lists against the code that declares them.

Checked: the plant parameter table (every name declared, its default equal to the code's and
to ``plant.yaml``'s, its unit and choices; every declared plant parameter listed), the
controller's gain presets table, the parameters the prose names (``controller.*``, ``slip.*``,
``-p name:=value``, "`name` (0.05 s" ...), and the command-line flags of ``vsc_run`` (its
table: names, choices, defaults; every flag listed) and of the other tools wherever the README
names one.

Pure Python, no rclpy: the node modules and ``vsc_bringup.run``/``replay`` import rclpy, so
their specs (``NODE_SPECS``, ``node_specs()``) and argument parsers (``build_parser``) are read
from their source with :mod:`ast`: the ``ParamSpec(...)``/``_P(...)`` and ``add_argument(...)``
calls themselves, their arguments evaluated as literals or as names the module defines or
imports. The spec tuples of the pure modules (``SIM_SPECS``, ``LYAPUNOV_SPECS`` ...) are
imported. A known disagreement is an ``xfail(strict=True)`` case in :data:`KNOWN`.
"""
from __future__ import annotations

import ast
import importlib
import re
from functools import cache
from pathlib import Path
from typing import Any

import pytest
import yaml

from vsc_allocator.actuator import ACTUATOR_SPECS
from vsc_allocator.allocation import ALLOCATION_SPECS
from vsc_allocator.slip_limiter import SLIP_SPECS
from vsc_controller.lyapunov import LYAPUNOV_SPECS, preset_values
from vsc_controller.pi import PI_SPECS
from vsc_controller.reference import REFERENCE_PRESETS, REFERENCE_SPECS
from vsc_plant.driver import SPEED_SPECS, STEER_SPECS
from vsc_plant.paramspec import ParamSpec
from vsc_plant.sim import SIM_SPECS
from vsc_plant.vehicle import VEHICLE_SPECS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'
PLANT = ROOT / 'src/vsc_plant/vsc_plant'
CONTROLLER = ROOT / 'src/vsc_controller/vsc_controller'
ALLOCATOR = ROOT / 'src/vsc_allocator/vsc_allocator'
BRINGUP = ROOT / 'src/vsc_bringup/vsc_bringup'

#: Where each tool builds its argument parser: (source file, function).
PARSERS = {
    'vsc_run': (BRINGUP / 'run.py', 'build_parser'),
    'vsc_replay': (BRINGUP / 'replay.py', 'build_parser'),
    'vsc_evaluate': (BRINGUP / 'evaluate.py', 'main'),
    'vsc_report': (BRINGUP / 'report.py', 'main'),
    'vsc_bag': (BRINGUP / 'bag/cli.py', 'main'),
    'step_accuracy.py': (ROOT / 'bench/step_accuracy.py', 'main'),
}
#: The tool a bare flag (a backtick span not naming a tool) belongs to, by the title of the
#: README section it is in; anywhere else: ``vsc_run``.
SECTION_TOOL = {'The closed loop': 'vsc_run', 'Replay': 'vsc_replay',
                'The main job': 'vsc_evaluate', 'Accuracy of the step': 'step_accuracy.py'}
#: Backticked names the README gives that are deliberately not parameters.
NOT_PARAMETERS = {'lyapunov.dr': 'the misspelling the README warns about',
                  'wire.decode_joint_state': 'a function (Performance)'}
#: Real disagreements between the README and the code, by test case id.
KNOWN: dict[str, str] = {}
NODE_PREFIXES = ('controller.', 'reference.', 'lyapunov.', 'pi.', 'allocator.', 'slip.',
                 'actuator.', 'vehicle.', 'steer.', 'speed.')


# --- the README ----------------------------------------------------------------------------

LINES = README.read_text().splitlines()
TEXT = '\n'.join(LINES)


def line_of(offset: int) -> int:
    return TEXT.count('\n', 0, offset) + 1


@cache
def sections() -> list[tuple[str, int, int]]:
    """(title, first line, last line) of every heading's section, lines 1-based."""
    heads = [(i + 1, m.group(1)) for i, line in enumerate(LINES)
             if (m := re.match(r'#+ (.*)', line))]
    ends = [n - 1 for n, _ in heads[1:]] + [len(LINES)]
    return [(title, n, end) for (n, title), end in zip(heads, ends)]


def section_of(line: int) -> str:
    return next(title for title, first, last in sections() if first <= line <= last)


def table(title: str) -> list[tuple[int, list[str]]]:
    """(line, cells) of the rows of the first markdown table in the section whose title
    starts with ``title`` (header and rule rows left out; ``\\|`` is a | inside a cell)."""
    first, last = next((a, b) for t, a, b in sections() if t.startswith(title))
    rows = []
    for n in range(first, last + 1):
        line = LINES[n - 1]
        if not line.startswith('|'):
            if rows:
                break
            continue
        cells = [c.strip().replace('\\|', '|') for c in re.split(r'(?<!\\)\|', line)[1:-1]]
        rows.append((n, cells))
    return [(n, cells) for n, cells in rows[2:]]


def spans(text: str) -> list[str]:
    return re.findall(r'`([^`\n]+)`', text)


def plant_table() -> list[tuple[int, str, str, str | None, str]]:
    """(line, name, default, unit or None, meaning) per parameter of the plant table; a row
    of several names ("`a`, `b` | 1.0, 0.1 | s") gives one entry per name, with the unit when
    the row has one per name or its names one unit."""
    out = []
    for n, (names, defaults, units, meaning) in table('Plant parameters'):
        names = spans(names)
        defaults = [d.strip() for d in defaults.split(',')] if len(names) > 1 else [defaults]
        units = [u.strip() for u in units.split(',')]
        assert len(defaults) == len(names), f'README.md:{n}: {len(names)} names, {defaults}'
        for i, name in enumerate(names):
            unit = units[i] if len(units) == len(names) else units[0] if len(names) == 1 else None
            out.append((n, name, defaults[i], unit, meaning))
    return out


# --- the code ------------------------------------------------------------------------------

class Unknown:
    """An argument the test cannot evaluate without running the code (``registered()``)."""

    def __repr__(self) -> str:
        return '<not a literal>'


@cache
def module_ast(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), str(path))


def value(node: ast.AST, path: Path) -> Any:
    """A literal, or a name the module assigns at top level or imports (from a pure module)."""
    try:
        return ast.literal_eval(node)
    except ValueError:
        pass
    module = module_ast(path)
    if isinstance(node, ast.Attribute):
        base = value(node.value, path)
        return Unknown() if isinstance(base, Unknown) else getattr(base, node.attr)
    if isinstance(node, ast.Name):
        for stmt in module.body:
            if (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1
                    and isinstance(stmt.targets[0], ast.Name)
                    and stmt.targets[0].id == node.id):
                return value(stmt.value, path)
            if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                    and stmt.target.id == node.id and stmt.value is not None):
                return value(stmt.value, path)
        for stmt in ast.walk(module):        # function-local imports too
            if isinstance(stmt, ast.ImportFrom) and stmt.level == 0:
                for alias in stmt.names:
                    if (alias.asname or alias.name) == node.id:
                        try:
                            return importlib.import_module(f'{stmt.module}.{alias.name}')
                        except ImportError:
                            return getattr(importlib.import_module(stmt.module), alias.name)
    return Unknown()


def source_specs(path: Path, owner: str, call: str = 'ParamSpec') -> list[ParamSpec]:
    """The specs of the tuple or function ``owner`` in a module that cannot be imported
    here, rebuilt from its ``ParamSpec(...)``/``_P(...)`` calls (an argument that is not a
    literal, such as ``choices=registered()``, left out) and the spec names it lists."""
    tree = next(s for s in module_ast(path).body
                if getattr(s, 'name', None) == owner
                or owner in [getattr(t, 'id', None) for t in getattr(s, 'targets', [])]
                or getattr(getattr(s, 'target', None), 'id', None) == owner)
    specs = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) in (call, '_P'):
            kwargs = {k.arg: value(k.value, path) for k in node.keywords}
            specs.append(ParamSpec(*(value(a, path) for a in node.args),
                                   **{k: v for k, v in kwargs.items()
                                      if not isinstance(v, Unknown)}))
        elif isinstance(node, ast.Name) and node.id.endswith('_SPEC'):
            specs.append(value(node, path))
    return specs


def named(prefix: str, specs, where: str, skip: tuple[str, ...] = ()) -> dict[str, tuple]:
    return {prefix + s.name: (s, where) for s in specs if s.name not in skip}


def vehicle(fields: tuple[str, ...] | None) -> dict[str, tuple]:
    """``vehicle.preset`` and ``vehicle.<field>`` (ros_common.declare_vehicle); the fields'
    defaults are the preset's, not the specs'."""
    where = 'vsc_plant/ros_common.py declare_vehicle'
    preset = source_specs(PLANT / 'ros_common.py', 'declare_vehicle')
    return {**named('vehicle.', preset, where),
            **named('vehicle.', [s for s in VEHICLE_SPECS if fields is None or s.name in fields],
                    'vsc_plant/vehicle.py VEHICLE_SPECS')}


@cache
def declared() -> dict[str, dict[str, tuple[ParamSpec, str]]]:
    """Per node, {ROS parameter name: (spec, where)}, as the nodes' __init__ declare them."""
    plant = {**named('', source_specs(PLANT / 'node.py', 'NODE_SPECS'), 'vsc_plant/node.py NODE_SPECS'),
             **named('', SIM_SPECS, 'vsc_plant/sim.py SIM_SPECS'),
             **named('steer.', STEER_SPECS, 'vsc_plant/driver.py STEER_SPECS'),
             **named('speed.', SPEED_SPECS, 'vsc_plant/driver.py SPEED_SPECS'),
             **vehicle(None)}
    controller = {
        **named('controller.', source_specs(CONTROLLER / 'node.py', 'node_specs'),
                'vsc_controller/node.py node_specs'),
        **named('reference.', REFERENCE_SPECS, 'vsc_controller/reference.py REFERENCE_SPECS'),
        **named('lyapunov.', LYAPUNOV_SPECS, 'vsc_controller/lyapunov.py LYAPUNOV_SPECS',
                skip=('min_speed',)),
        **named('pi.', PI_SPECS, 'vsc_controller/pi.py PI_SPECS', skip=('min_speed',)),
        **vehicle(value(ast.Name('VEHICLE_FIELDS'), CONTROLLER / 'node.py'))}
    allocator = {
        **named('', source_specs(ALLOCATOR / 'node.py', 'NODE_SPECS'), 'vsc_allocator/node.py NODE_SPECS'),
        **named('allocator.', ALLOCATION_SPECS, 'vsc_allocator/allocation.py ALLOCATION_SPECS'),
        **named('slip.', SLIP_SPECS, 'vsc_allocator/slip_limiter.py SLIP_SPECS'),
        **named('actuator.', ACTUATOR_SPECS, 'vsc_allocator/actuator.py ACTUATOR_SPECS'),
        **vehicle(value(ast.Name('VEHICLE_FIELDS'), ALLOCATOR / 'node.py'))}
    return {'plant': plant, 'controller': controller, 'allocator': allocator}


def declaring(name: str) -> dict[str, tuple[ParamSpec, str]]:
    """{node: (spec, where)} of the nodes that declare ``name``; ``p.*`` and ``p.<field>``
    match any name under ``p.``."""
    if name.endswith(('.*', '>')):
        prefix = name[:name.index('.') + 1]
        return {node: next(iter(v.values())) for node, params in declared().items()
                if (v := {k: s for k, s in params.items() if k.startswith(prefix)})}
    return {node: params[name] for node, params in declared().items() if name in params}


@cache
def parser_options(tool: str) -> dict[str, dict[str, Any]]:
    """{option string: add_argument keywords} of a tool's parser, read from its source."""
    path, function = PARSERS[tool]
    tree = next(s for s in ast.walk(module_ast(path))
                if isinstance(s, ast.FunctionDef) and s.name == function)
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'attr', None) == 'add_argument':
            keywords = {k.arg: value(k.value, path) for k in node.keywords}
            for arg in node.args:
                out[ast.literal_eval(arg)] = keywords
    return out


def same(readme: str, code: Any) -> bool:
    """A README value against a code value: numbers as floats, true/false, else strings."""
    if isinstance(code, bool):
        return readme == str(code).lower()
    if isinstance(code, (int, float)):
        try:
            return float(readme) == float(code)
        except ValueError:
            return False
    return readme == str(code)


def xfail_known(cases: list[tuple], ids: list[str]) -> list:
    return [pytest.param(*case, id=i, marks=pytest.mark.xfail(strict=True, reason=KNOWN[i]))
            if i in KNOWN else pytest.param(*case, id=i) for case, i in zip(cases, ids)]


def flatten(tree: dict, prefix: str = '') -> dict[str, Any]:
    out = {}
    for key, val in tree.items():
        out.update(flatten(val, f'{prefix}{key}.') if isinstance(val, dict) else {prefix + key: val})
    return out


# --- the plant table -----------------------------------------------------------------------

PLANT_ROWS = plant_table()


@pytest.mark.parametrize('line, name, default, unit, meaning',
                         xfail_known(PLANT_ROWS, [r[1] for r in PLANT_ROWS]))
def test_plant_table_matches_the_specs(line, name, default, unit, meaning):
    found = declaring(name).get('plant')
    assert found, f'README.md:{line}: plant parameter {name!r} is not declared by the plant'
    spec, where = found
    if '<' in name:                          # vehicle.<field>: the preset's numbers
        assert default == 'from the preset', f'README.md:{line}: {name} default {default!r}'
        return
    assert same(default, spec.default), (
        f'README.md:{line}: {name} default {default!r} in the README, {spec.default!r} in {where}')
    yaml_file = flatten(yaml.safe_load((PLANT / 'config/plant.yaml').read_text())['/**']
                        ['ros__parameters'])
    if name in yaml_file:
        assert same(default, yaml_file[name]), (f'README.md:{line}: {name} default {default!r} '
                                                f'in the README, {yaml_file[name]!r} in plant.yaml')
    if unit is not None:
        readme_unit = re.sub(r'\s*\(.*\)', '', unit).replace('-', '')     # "s (wall)", "-"
        assert readme_unit == spec.unit, (
            f'README.md:{line}: {name} unit {unit!r} in the README, {spec.unit!r} in {where}')
    if spec.choices and ',' not in LINES[line - 1].split('|')[1]:
        missing = [c for c in spec.choices if f'`{c}`' not in meaning]
        assert not missing, (f'README.md:{line}: {name} choices {spec.choices} in {where}, '
                             f'the README does not name {missing}')


PLANT_NAMES = sorted(declared()['plant'])


@pytest.mark.parametrize('name', xfail_known([(n,) for n in PLANT_NAMES], PLANT_NAMES))
def test_every_plant_parameter_is_in_the_table(name):
    listed = {row[1] for row in PLANT_ROWS}
    placeholders = [n[:n.index('<')] for n in listed if '<' in n]
    where = declared()['plant'][name][1]
    assert name in listed or name.startswith(tuple(placeholders)), (
        f'plant parameter {name!r} ({where}) is not in the README plant table')


# --- the controller ------------------------------------------------------------------------

PRESET_ROWS = table('The controller')


@pytest.mark.parametrize('line, cells', PRESET_ROWS, ids=[c[0].strip('`') for _, c in PRESET_ROWS])
def test_controller_preset_table(line, cells):
    """| preset | Gamma | D | reference | use |: against the presets and their parameter files."""
    name, gamma, d, reference, _ = cells
    name = name.strip('`')
    code = {**{f'lyapunov.{k}': v for k, v in preset_values(name).items()},
            **{f'reference.{k}': v for k, v in REFERENCE_PRESETS[name].items()}}
    number = r'(\d[\d.e+-]*)'
    readme = {'lyapunov.gamma_f': re.match(number, gamma)[1]}
    readme['lyapunov.gamma_r'] = readme['lyapunov.gamma_f']                  # "per axle"
    bounds = re.search(rf'projected on \[{number}, {number}\]', gamma)
    readme['lyapunov.projection'] = 'true' if bounds else 'false'
    if bounds:
        readme.update({'lyapunov.cf_min': bounds[1], 'lyapunov.cr_min': bounds[1],
                       'lyapunov.cf_max': bounds[2], 'lyapunov.cr_max': bounds[2]})
    gain = re.search(number + r'\s*$', d)[1]
    readme.update({'lyapunov.d_r': gain} if 'D22' in d else
                  {'lyapunov.d_v': gain, 'lyapunov.d_r': gain})
    cap = re.search(rf'capped at {number} mu g', reference)
    readme['reference.friction_cap'] = 'true' if cap else 'false'
    assert cap or 'no friction cap' in reference, f'README.md:{line}: {reference!r}'
    if cap:
        readme['reference.cap_k'] = cap[1]
    params = yaml.safe_load((CONTROLLER / f'config/lyapunov_{name}.yaml').read_text())
    in_file = flatten(params['/**']['ros__parameters'])
    for key, text in readme.items():
        assert same(text, code[key]), (f'README.md:{line}: preset {name}: {key} {text!r} in '
                                       f'the README, {code[key]!r} in the code')
        if key in in_file:
            assert same(text, in_file[key]), (
                f'README.md:{line}: preset {name}: {key} {text!r} in the README, '
                f'{in_file[key]!r} in vsc_controller/config/lyapunov_{name}.yaml')


def test_controller_vehicle_parameters_are_the_ones_listed():
    match = re.search(r"the vehicle's ((?:`\w+`(?:,\s+|\s+and\s+)?)+)", TEXT)
    readme = set(spans(match[1]))
    code = {n.removeprefix('vehicle.') for n in declared()['controller']
            if n.startswith('vehicle.') and n != 'vehicle.preset'}
    assert readme == code, (f'README.md:{line_of(match.start())}: the controller reads the '
                            f"vehicle's {sorted(readme)} in the README, {sorted(code)} in "
                            'vsc_controller/node.py VEHICLE_FIELDS')


@pytest.mark.parametrize('node, title', [('controller', 'The controller'),
                                         ('allocator', 'The allocator')])
def test_every_parameter_of_a_node_is_named_in_its_section(node, title):
    first, last = next((a, b) for t, a, b in sections() if t.startswith(title))
    named_there = set(spans('\n'.join(LINES[first - 1:last])))
    prefixes = tuple(n[:-1] for n in named_there if n.endswith('.*'))
    missing = [n for n in declared()[node] if n not in named_there and not n.startswith(prefixes)]
    assert not missing, f'README.md:{first}-{last} ("{title}") does not name {node} {missing}'


# --- parameters named in the prose ---------------------------------------------------------

def prose_names() -> list[tuple[int, str]]:
    """Backticked ``prefix.name`` (``controller.mu``, ``slip.*``) and ``name:=value``."""
    found = [(line_of(m.start()), m[1]) for m in re.finditer(r'`([a-z_]+\.[\w.*<>]+)`', TEXT)
             if m[1].startswith(NODE_PREFIXES) and not m[1].endswith(('.py', '.yaml'))]
    found += [(line_of(m.start()), m[1]) for m in re.finditer(r'(?<![\w.])([a-z_][\w.]*):=', TEXT)]
    return sorted(set(found))


def prose_defaults() -> list[tuple[int, str, float]]:
    """"`name` (0.05 s", "`name` (default 1 ms", "`name`, default 0.1", "`name`, 0.05 s"."""
    pattern = (r'`([a-z_][\w.]*)`(?:\s+\(|,?\s+default\s+|,\s+)(?:default\s+)?'
               r'(\d[\d.e+-]*)\s*(ms|s|m/s)?\b')
    return [(line_of(m.start()), m[1], float(m[2]) * (1e-3 if m[3] == 'ms' else 1.0))
            for m in re.finditer(pattern, TEXT) if m[1] not in NOT_PARAMETERS]


PROSE_NAMES = [p for p in prose_names() if p[1] not in NOT_PARAMETERS]


@pytest.mark.parametrize('line, name', PROSE_NAMES, ids=[f'{n}@{l}' for l, n in PROSE_NAMES])
def test_parameters_named_in_the_prose_are_declared(line, name):
    assert declaring(name), f'README.md:{line}: parameter {name!r} is declared by no node'


def test_the_names_that_are_not_parameters_are_not_declared():
    for name, why in NOT_PARAMETERS.items():
        assert name in TEXT and not declaring(name), f'{name} ({why})'


PROSE_DEFAULTS = prose_defaults()


@pytest.mark.parametrize('line, name, default', PROSE_DEFAULTS,
                         ids=[f'{n}@{l}' for l, n, _ in PROSE_DEFAULTS])
def test_defaults_given_in_the_prose(line, name, default):
    nodes = declaring(name)
    assert nodes, f'README.md:{line}: parameter {name!r} is declared by no node'
    for node, (spec, where) in nodes.items():
        assert float(spec.default) == default, (
            f'README.md:{line}: {name} default {default:g} in the README, '
            f'{spec.default!r} in {where} ({node})')


# --- command-line flags --------------------------------------------------------------------

def run_table() -> list[tuple[int, str, list[str] | None, str]]:
    """(line, flag, choices the README lists or None, meaning) per flag of the vsc_run table."""
    out = []
    for n, (flags, meaning) in table('The closed loop'):
        for span in spans(flags):
            flag, _, arg = span.partition(' ')
            choices = arg.split('|') if '|' in arg and arg.islower() else None
            if flag != '--ros-args':                  # rcl's, split off by split_ros_args
                out.append((n, flag, choices, meaning))
    return out


RUN_ROWS = run_table()


@pytest.mark.parametrize('line, flag, choices, meaning', RUN_ROWS, ids=[r[1] for r in RUN_ROWS])
def test_run_table_matches_the_parser(line, flag, choices, meaning):
    options = parser_options('vsc_run')
    assert flag in options, f'README.md:{line}: vsc_run has no flag {flag}'
    code = options[flag]
    if choices is not None and code.get('choices') is not None:
        assert set(choices) == set(code['choices']), (
            f'README.md:{line}: {flag} choices {choices} in the README, {code["choices"]} in run.py')
    claimed = re.search(r'`([\w.-]+)` \(default|default `([\w.-]+)`', meaning)
    if claimed:
        readme = claimed[1] or claimed[2]
        assert same(readme, code.get('default')), (
            f'README.md:{line}: {flag} default {readme!r} in the README, '
            f'{code.get("default")!r} in run.py')


def test_every_run_flag_is_in_the_table():
    listed = {row[1] for row in RUN_ROWS}
    missing = sorted(set(parser_options('vsc_run')) - listed - {'-h', '--help'})
    assert not missing, f'vsc_run flags missing from the README table: {missing}'


def flags_named() -> list[tuple[int, str, str]]:
    """(line, tool, flag) of every ``--flag`` in a code line or backtick span: the tool the
    line or span names before it, else its section's (:data:`SECTION_TOOL`); what follows
    ``--ros-args`` is rcl's."""
    tool_re = r'\b(vsc_(?:run|replay|evaluate|report|bag)|\w+\.py)\b'
    out = []
    for n, line in enumerate(LINES, 1):
        pieces = [line.split('#')[0]] if line.startswith('    ') else spans(line)
        for piece in pieces:
            piece = piece.split('--ros-args')[0]
            tool = next((t for s, t in SECTION_TOOL.items() if section_of(n).startswith(s)),
                        'vsc_run')
            named_tool = re.search(tool_re, piece)
            if named_tool:
                tool, piece = named_tool[1], piece[named_tool.end():]
            out += [(n, tool, f) for f in re.findall(r'(?<![\w-])--[a-z][\w-]*', piece)]
    return out


FLAGS = flags_named()


@pytest.mark.parametrize('line, tool, flag', FLAGS, ids=[f'{t} {f}@{n}' for n, t, f in FLAGS])
def test_flags_named_in_the_readme_exist(line, tool, flag):
    assert tool in PARSERS, f'README.md:{line}: {flag} of {tool}, a tool this test does not know'
    assert flag in parser_options(tool), f'README.md:{line}: {tool} has no flag {flag}'


def flag_defaults() -> list[tuple[int, str, str, str]]:
    """"`--flag value`, the default" and "`--flag` (..., default value)" in the prose."""
    out = []
    for pattern in (r'`(--[a-z-]+) ([\w.-]+)`,? \(?the default',
                    r'`(--[a-z-]+)` \((?:[^()`]*?, )?default ([^,);\s]+)'):
        for m in re.finditer(pattern, TEXT):
            n = line_of(m.start())
            tool = next((t for s, t in SECTION_TOOL.items() if section_of(n).startswith(s)),
                        'vsc_run')
            out.append((n, tool, m[1], m[2]))
    return out


FLAG_DEFAULTS = flag_defaults()


@pytest.mark.parametrize('line, tool, flag, default', FLAG_DEFAULTS,
                         ids=[f'{t} {f}@{n}' for n, t, f, _ in FLAG_DEFAULTS])
def test_flag_defaults_in_the_prose(line, tool, flag, default):
    code = parser_options(tool)[flag].get('default')
    assert same(default, code), (f'README.md:{line}: {tool} {flag} default {default!r} in the '
                                 f'README, {code!r} in {PARSERS[tool][0].name}')


def test_the_readme_was_read():
    """The parsers above found what they should (a README reshuffle must not empty them)."""
    assert len(PLANT_ROWS) >= 28 and len(PRESET_ROWS) == 2 and len(RUN_ROWS) >= 19
    assert len(PROSE_DEFAULTS) >= 10 and len(FLAGS) >= 40 and len(FLAG_DEFAULTS) >= 3
