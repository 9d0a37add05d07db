"""The portable genotype file (docs/genotype-format.md): a pure file format, dict <-> Genotype.

The file holds everything needed to evaluate the network without this package: elements, layers,
link types, weights, activation and learning tags, and the History that made it. Floats are written
with Python's shortest round-tripping repr, so export -> import -> export is exact. The fields are
genotype.py's field tables; moving files in and out of a database is evolution/transfer.py.
"""

from __future__ import annotations

import errno
import json
import math
import os
from pathlib import Path
from typing import Any

from . import __version__
from .catalog import MIN_WEIGHT_CLAMP
from .errors import GenotypeError, UserError
from .genotype import (
    ACTUATOR_FIELDS,
    CORE_KINDS,
    LINK_TYPES,
    NEURON_FIELDS,
    PORT_FIELDS,
    SENSOR_FIELDS,
    SUBSTRATE_FIELDS,
    SYNAPSE_FIELDS,
    ActuatorGene,
    GeneField,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
    check_genotype,
)

# Integers land in the database's INTEGER columns (32-bit on PostgreSQL).
INT32_MAX = 2**31 - 1
FORMAT = "dxnn-genotype"
VERSION = 1
# The width of the history table's operator and element columns (models/history.py).
HISTORY_TEXT_MAX = 64
_SECTIONS = (
    ("sensors", SensorGene, SENSOR_FIELDS),
    ("actuators", ActuatorGene, ACTUATOR_FIELDS),
    ("neurons", NeuronGene, NEURON_FIELDS),
    ("synapses", SynapseGene, SYNAPSE_FIELDS),
)


def _present(field: GeneField, link_type: str | None) -> bool:
    return field.link_types is None or link_type in field.link_types


def _entry(gene, fields: tuple[GeneField, ...]) -> dict[str, Any]:
    link_type = getattr(gene, "link_type", None)
    return {
        f.file_key: list(value) if isinstance(value := getattr(gene, f.attr), tuple) else value
        for f in fields
        if _present(f, link_type)
    }


def _substrate_entry(substrate: SubstrateGene) -> dict[str, Any]:
    return {
        **_entry(substrate, SUBSTRATE_FIELDS),
        "inputs": [_entry(port, PORT_FIELDS) for port in substrate.inputs],
        "outputs": [_entry(port, PORT_FIELDS) for port in substrate.outputs],
    }


def genotype_to_dict(genotype: Genotype) -> dict[str, Any]:
    core: dict[str, Any] = {
        "kind": genotype.kind,
        "generation": genotype.generation,
        "parameters": genotype.parameters,
    }
    if genotype.substrate is not None:  # a neural core's file is as it always was
        core["substrate"] = _substrate_entry(genotype.substrate)
    return {
        "core": core,
        **{
            section: [_entry(gene, fields) for gene in getattr(genotype, section)]
            for section, _, fields in _SECTIONS
        },
    }


def document(
    genotype: Genotype,
    *,
    scape: str,
    scape_options: dict[str, Any],
    weight_clamp: float,
    source: dict[str, Any],
    history: list[dict[str, Any]],
) -> dict[str, Any]:
    """The whole file: format, scape and its options, clamp, where it came from, genes and
    History."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "scape": scape,
        "scape_options": scape_options,
        "weight_clamp": weight_clamp,
        "source": {**source, "dxnn_db": __version__},
        **genotype_to_dict(genotype),
        "history": history,
    }


def _strict_json(value: Any) -> bool:
    try:
        json.dumps(value, allow_nan=False)
    except (ValueError, TypeError):
        return False
    return True


class _Reader:
    """Reads a decoded JSON document, naming the path of the first thing that is wrong."""

    def __init__(self, origin: str):
        self.origin = origin

    def fail(self, path: str, problem: str) -> GenotypeError:
        return GenotypeError(f"{self.origin}: {path} {problem}")

    def get(self, mapping: Any, key: str, path: str, kind, *, optional: bool = False) -> Any:
        if not isinstance(mapping, dict):
            raise self.fail(path, "must be an object")
        if key not in mapping:
            if optional:
                return None
            raise self.fail(f"{path}.{key}", "is missing")
        return self.check(mapping[key], f"{path}.{key}", kind, optional=optional)

    def check(self, value: Any, path: str, kind, *, optional: bool = False) -> Any:
        if value is None and optional:
            return None
        if kind == "int":
            ok = isinstance(value, int) and not isinstance(value, bool)
            if ok and not -INT32_MAX <= value <= INT32_MAX:  # the database's integer columns
                raise self.fail(path, f"must lie within ±{INT32_MAX:,}, got {value}")
        elif kind == "number":
            ok = (
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and math.isfinite(value)
            )
            value = float(value) if ok else value
        elif kind == "str":
            ok = isinstance(value, str)
        elif kind == "bool":
            ok = isinstance(value, bool)
        elif kind == "list":
            ok = isinstance(value, list)
        else:
            ok = isinstance(value, dict)
            if ok and not _strict_json(value):  # a JSON column refuses NaN and infinities
                raise self.fail(path, "must hold only finite numbers (no NaN or Infinity)")
        if not ok:
            names = {
                "int": "an integer",
                "number": "a finite number",
                "str": "a string",
                "bool": "true or false",
                "list": "a list",
                "dict": "an object",
            }
            raise self.fail(path, f"must be {names[kind]}, got {json.dumps(value)[:40]}")
        return value

    def numbers(self, mapping: Any, key: str, path: str, kind: str = "number") -> tuple:
        values = self.get(mapping, key, path, "list")
        return tuple(self.check(v, f"{path}.{key}[{i}]", kind) for i, v in enumerate(values))

    def field(self, entry: Any, field: GeneField, path: str) -> Any:
        """One gene field of a file entry, checked against its kind."""
        if field.kind in ("ints", "numbers"):
            return self.numbers(entry, field.file_key, path, field.kind.removesuffix("s"))
        return self.get(entry, field.file_key, path, field.kind, optional=field.optional)


def weight_clamp_of(document: dict[str, Any], origin: str) -> float | None:
    """The file's weight clamp, a finite number >= MIN_WEIGHT_CLAMP (None when absent: the
    default 10π)."""
    read = _Reader(origin)
    clamp = read.get(document, "weight_clamp", "$", "number", optional=True)
    if clamp is not None and clamp < MIN_WEIGHT_CLAMP:
        raise read.fail("$.weight_clamp", f"must be >= {MIN_WEIGHT_CLAMP:g}, got {clamp!r}")
    return clamp


def evolved_under(document: dict[str, Any], origin: str) -> dict[str, Any]:
    """The configuration keys the file records about the run it came from (its scape's options
    and weight clamp): a layer for the configuration of a population made for it, or of a test
    of it."""
    made: dict[str, Any] = {"scape": scape_options_of(document, origin)}
    if (clamp := weight_clamp_of(document, origin)) is not None:
        made["weight_clamp"] = clamp
    return made


def genotype_from_dict(data: dict[str, Any], label: str, origin: str) -> Genotype:
    read = _Reader(origin)
    weight_clamp_of(data, origin)
    core = read.get(data, "core", "$", "dict")
    kind = read.get(core, "kind", "$.core", "str")
    if kind not in CORE_KINDS:
        raise read.fail("$.core.kind", f"must be one of {', '.join(CORE_KINDS)}, got {kind!r}")
    genes: dict[str, list] = {}
    for section, gene_class, fields in _SECTIONS:
        genes[section] = []
        for i, entry in enumerate(read.get(data, section, "$", "list")):
            path = f"$.{section}[{i}]"
            link_type = None
            if gene_class is SynapseGene:
                link_type = read.get(entry, "type", path, "str")
                if link_type not in LINK_TYPES:
                    raise read.fail(
                        f"{path}.type", f"must be one of {', '.join(LINK_TYPES)}, got {link_type!r}"
                    )
            values = {
                f.attr: read.field(entry, f, path) if _present(f, link_type) else None
                for f in fields
            }
            if gene_class is NeuronGene and not 0 <= values["layer"] < 1:
                raise read.fail(f"{path}.layer", f"must lie in [0, 1), got {values['layer']!r}")
            if gene_class is SynapseGene and not values["weights"]:
                raise read.fail(f"{path}.weights", "must not be empty")
            # An absent optional table or flag is its default, as in the gene.
            for f in fields:
                if values[f.attr] is None and f.kind in ("dict", "bool"):
                    values[f.attr] = {} if f.kind == "dict" else False
            genes[section].append(gene_class(**values))
        numbers = [g.number for g in genes[section]]
        if len(set(numbers)) != len(numbers):
            raise read.fail(f"$.{section}", "has two entries with the same number")
    genotype = Genotype(
        label=label,
        kind=kind,
        generation=read.get(core, "generation", "$.core", "int"),
        parameters=read.get(core, "parameters", "$.core", "dict", optional=True) or {},
        **{section: tuple(values) for section, values in genes.items()},
        substrate=_substrate_from(read, core, kind),
    )
    try:  # every reference, length and tag, exactly as the runtime will read them
        check_genotype(genotype)
    except GenotypeError as err:
        raise GenotypeError(f"{origin}: {str(err).removeprefix(f'agent {label}: ')}") from None
    if any(len(s.weights) != 1 for s in genotype.synapses if s.link_type in ("neuron", "single")):
        raise read.fail("$.synapses", "has a neuron or single link with more than one weight")
    return genotype


def _substrate_from(read: _Reader, core: dict[str, Any], kind: str) -> SubstrateGene | None:
    """$.core.substrate: present exactly for a substrate core; its fields and ports checked
    here by kind, their meaning (densities, geometries, CPPs, CEP) by check_genotype."""
    path = "$.core.substrate"
    if kind != "substrate":
        if core.get("substrate") is not None:
            raise read.fail(path, f"must be absent: a {kind} core has no substrate")
        return None
    entry = read.get(core, "substrate", "$.core", "dict")
    ports = {}
    for side in ("inputs", "outputs"):
        ports[side] = []
        for i, port in enumerate(read.get(entry, side, path, "list")):
            values = {f.attr: read.field(port, f, f"{path}.{side}[{i}]") for f in PORT_FIELDS}
            ports[side].append(PortGene(**values))
    values = {f.attr: read.field(entry, f, path) for f in SUBSTRATE_FIELDS}
    return SubstrateGene(**values, inputs=tuple(ports["inputs"]), outputs=tuple(ports["outputs"]))


def weight_problem(genotype: Genotype, bound: float) -> str | None:
    """The first weight or bias whose magnitude exceeds `bound`, described; else None."""
    for synapse in sorted(genotype.synapses, key=lambda s: s.number):
        for i, weight in enumerate(synapse.weights):
            if abs(weight) > bound:
                return (
                    f"synapse {synapse.number} has weight {weight!r} (index {i}) beyond ±{bound:g}"
                )
    for neuron in sorted(genotype.neurons, key=lambda n: n.number):
        if neuron.bias is not None and abs(neuron.bias) > bound:
            return f"neuron {neuron.number} has bias {neuron.bias!r} beyond ±{bound:g}"
    return None


def scape_of(document: dict[str, Any], origin: str) -> str:
    return _Reader(origin).get(document, "scape", "$", "str")


def scape_options_of(document: dict[str, Any], origin: str) -> dict[str, Any]:
    """The scape options the genotype was evolved under ({} in files written before they were
    recorded: the scape's defaults)."""
    return _Reader(origin).get(document, "scape_options", "$", "dict", optional=True) or {}


def history_of(document: dict[str, Any], origin: str) -> list[dict[str, Any]]:
    """The file's History entries, checked: generation, operator, element, info."""
    read = _Reader(origin)
    entries = read.get(document, "history", "$", "list", optional=True) or []
    rows = []
    for seq, entry in enumerate(entries):
        path = f"$.history[{seq}]"
        row = dict(
            generation=read.get(entry, "generation", path, "int"),
            operator=read.get(entry, "operator", path, "str"),
            element=read.get(entry, "element", path, "str"),
            info=read.get(entry, "info", path, "dict", optional=True) or {},
        )
        for key in ("operator", "element"):  # their columns' width: refused alike on both back
            if len(row[key]) > HISTORY_TEXT_MAX:  # ends (SQLite would store any length)
                raise read.fail(
                    f"{path}.{key}",
                    f"must be at most {HISTORY_TEXT_MAX} characters, got {len(row[key]):,}",
                )
        rows.append(row)
    return rows


def check_writable(path: Path) -> None:
    """A UserError when `path` cannot be a file to write: a directory, or in a missing folder
    (checked before any work, so a mistyped path costs nothing)."""
    if path.is_dir():
        raise UserError(f"cannot write {path}: it is a directory; give a file name")
    if not path.parent.is_dir():
        raise UserError(
            f"cannot write {path}: directory {path.parent} does not exist; create it first "
            f"(mkdir -p {path.parent})"
        )


def write_file(document: dict[str, Any], path: Path) -> None:
    """Write a genotype file whole or not at all (write_output)."""
    write_output(path, json.dumps(document, indent=1) + "\n")


def write_output(path: Path, data: str | bytes) -> None:
    """Write an output file whole or not at all: into a temporary file beside it, then renamed
    over it. Through a symbolic link, beside and over the file it points to (the link stays a
    link). A target that is not a regular file (a device such as /dev/null or /dev/full, a FIFO)
    is written directly: renaming over it would replace the device with a file. A full disk is
    an OSError (a fault of the machine: cli/main.py says it in one line, exit 3)."""
    check_writable(path)
    target = Path(os.path.realpath(path))  # every link followed, as open() would
    if target != path.absolute():
        check_writable(target)
    if target.exists() and not target.is_file():
        try:
            with open(target, "wb" if isinstance(data, bytes) else "w") as handle:
                handle.write(data)
        except OSError as err:
            if err.errno in _PATH_ERRORS:
                raise UserError(
                    f"cannot write {path}: {err.strerror}; choose another path"
                ) from None
            raise OSError(err.errno, err.strerror, str(path)) from err  # named in the one line
        return
    # One of this process's own: two commands writing the same target never share it.
    temporary = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    try:
        if isinstance(data, bytes):
            temporary.write_bytes(data)
        else:
            temporary.write_text(data)
        temporary.replace(target)
    except OSError as err:
        temporary.unlink(missing_ok=True)
        if err.errno in _PATH_ERRORS:  # the path given is wrong; a full disk is not the user's
            raise UserError(f"cannot write {path}: {err.strerror}; choose another path") from None
        raise


# A file path the user can correct (the rest, e.g. a full disk, are faults of the machine).
_PATH_ERRORS = (
    errno.ENOENT,
    errno.ENOTDIR,
    errno.EISDIR,
    errno.EACCES,
    errno.EPERM,
    errno.ENAMETOOLONG,
)


def read_file(path: Path) -> dict[str, Any]:
    if path.exists() and not path.is_file() and not path.is_dir():
        # A FIFO would block until something writes it; a device is no genotype file.
        raise UserError(
            f"genotype file {path} is not a regular file (a FIFO or a device): give the .json file"
        )
    try:
        document = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"genotype file {path} does not exist") from None
    except IsADirectoryError:
        raise UserError(f"genotype file {path} is a directory: give the .json file") from None
    except RecursionError:
        raise GenotypeError(f"{path}: nested too deeply to be a genotype file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"cannot read genotype file {path}: {err}") from None
    except json.JSONDecodeError as err:
        raise GenotypeError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise GenotypeError(f'{path}: not a dxnn genotype file (its "format" is not {FORMAT!r})')
    version = document.get("version")
    if type(version) is not int:  # 1.0 and true equal 1 in Python
        got = f"got {json.dumps(version)}" if "version" in document else "it has none"
        raise GenotypeError(
            f'{path}: a genotype file\'s "version" is an integer ({got}): this dxnn_db reads '
            f'version {VERSION}, written "version": {VERSION}'
        )
    if version != VERSION:
        newer = "; upgrade dxnn_db" if version > VERSION else ""
        raise GenotypeError(
            f"{path}: genotype format version {version!r} is not supported by this dxnn_db "
            f"(it reads version {VERSION}){newer}"
        )
    history_of(document, str(path))  # checked before anything is stored (it is stored last)
    return document
