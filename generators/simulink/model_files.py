"""Finding the library block's instances in a Simulink model file, which is untrusted input.

Three framings hold a model:
- ``.slx``: a zip (OPC package) of XML parts, ``simulink/blockdiagram.xml`` and, since R2013a
  or so, one ``simulink/systems/system_*.xml`` per system, referenced by ``<System Ref=...>``;
- ``.mdl`` classic: the nested-brace text grammar (``mdl_classic``);
- ``.mdl`` as saved by recent releases: the same XML parts as text, between
  ``__MWOPC_PART_BEGIN__ /path`` lines (a small classic ``Model { }`` stub comes first).

Everything is read in memory: the zip is never extracted, sizes are capped before anything is
decompressed or parsed, XML is parsed with no DTD (so no entities, no external references), and
every failure becomes one ``ModelFileError`` naming the file and what is wrong.
"""
from __future__ import annotations

import io
import lzma
import os
import re
import stat
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from xml.etree.ElementTree import ParseError

import defusedxml
import defusedxml.ElementTree as SafeET

from generators.model.config import shown
from generators.model.variables import SIMULINK_BLOCK
from generators.simulink import mdl_classic

MAX_FILE = 128 * 2 ** 20      # bytes of a model file on disk
MAX_PART = 32 * 2 ** 20       # bytes of one XML part, declared or decompressed
MAX_TOTAL = 64 * 2 ** 20      # bytes of all parts read from one file
MAX_MEMBERS = 20_000          # zip members
MAX_NESTING = 200             # subsystems inside subsystems

LINK_PARAMETERS = ("SourceBlock", "ReferenceBlock")
OPC_PACKAGE = "__MWOPC_PACKAGE_BEGIN__"
OPC_PART = re.compile(r"^__MWOPC_PART_BEGIN__ (\S+)( BASE64)?[ \t]*\r?$", re.MULTILINE)
OPC_END = re.compile(r"^__MWOPC_PACKAGE_END__", re.MULTILINE)
SYSTEM_REF = re.compile(r"[A-Za-z0-9_]{1,64}")


class ModelFileError(ValueError):
    """A model file that cannot be read; the message names the file and the reason."""


@dataclass(frozen=True)
class Instance:
    """One instance of the library block: where it is and its dialog values as written."""
    path: str          # model/subsystem/.../block, '/' inside a name written '//'
    parameters: dict   # mask parameter -> value text


def display(path: str) -> str:
    """A block path on one line (Simulink names often hold newlines)."""
    return path.replace("\n", " ")


def _child_path(parent: str, name: str) -> str:
    name = name.replace("/", "//")
    return f"{parent}/{name}" if parent else name


def _is_library_block(parameters: dict) -> bool:
    return any(parameters.get(k) == SIMULINK_BLOCK for k in LINK_PARAMETERS)


# --- the file ---------------------------------------------------------------------------

def read_instances(path) -> tuple[str, list]:
    """(model name, every instance of the library block in the file, in file order)."""
    path = Path(path)
    try:
        data = _read_regular_file(path)
    except OSError as e:
        raise ModelFileError(f"cannot read model {path}: {e.strerror}") from None
    reader = _Reader(path)
    if data[:4] == b"PK\x03\x04" or path.suffix.lower() == ".slx":
        return reader.from_parts(reader.zip_parts(data))
    text = _decode(data)
    if OPC_PACKAGE in text[:65536]:
        return reader.from_parts(reader.text_parts(text))
    return reader.from_classic(text)


def _read_regular_file(path: Path) -> bytes:
    """The file's bytes; a FIFO or a device is refused, not waited on: it is opened without
    blocking and checked on the open descriptor (no window for a swap after a stat)."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ModelFileError(f"{path}: not a regular file (a model is a .slx or .mdl file)")
        if info.st_size > MAX_FILE:
            raise ModelFileError(f"{path}: {info.st_size} bytes is more than the {MAX_FILE} a "
                                 "model file may have")
        data = f.read(MAX_FILE + 1)
    if len(data) > MAX_FILE:
        raise ModelFileError(f"{path}: more than {MAX_FILE} bytes")
    return data


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")  # older .mdl files are in the platform's encoding


class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.total = 0
        self.systems = set()  # system parts already read: each belongs to one subsystem

    def error(self, what: str) -> ModelFileError:
        return ModelFileError(f"{self.path}: {what}")

    def check_member_name(self, name: str) -> None:
        parts = PurePosixPath(name).parts
        if (not name or "\\" in name or "\0" in name or name.startswith("/")
                or ":" in (parts[0] if parts else "") or ".." in parts):
            raise self.error(f"the member name {shown(name)} points outside the package "
                             "(refused: a model file never needs that)")

    def count(self, name: str, size: int) -> None:
        if size > MAX_PART:
            raise self.error(f"{name} is {size} bytes, more than the {MAX_PART} a part may "
                             "have (refused before decompressing)")
        self.total += size
        if self.total > MAX_TOTAL:
            raise self.error(f"the XML parts exceed {MAX_TOTAL} bytes in total")

    # --- framings ---

    def zip_parts(self, data: bytes) -> dict:
        try:
            with zipfile.ZipFile(io.BytesIO(data)) as package:
                members = package.infolist()
                if len(members) > MAX_MEMBERS:
                    raise self.error(f"{len(members)} zip members, more than {MAX_MEMBERS}")
                for m in members:
                    self.check_member_name(m.filename)
                parts = {}
                for m in members:
                    if not _wanted(m.filename):
                        continue
                    self.count(m.filename, m.file_size)
                    with package.open(m) as f:
                        content = f.read(MAX_PART + 1)
                    if len(content) > MAX_PART:
                        raise self.error(f"{m.filename} decompresses to more than {MAX_PART} "
                                         "bytes")
                    parts[m.filename] = content
                return parts
        except zipfile.BadZipFile as e:
            raise self.error(f"not a readable zip (.slx) package: {e}") from None
        except (RuntimeError, NotImplementedError, EOFError, OSError, zlib.error,
                lzma.LZMAError) as e:
            raise self.error(f"a zip member cannot be read: {e}") from None

    def text_parts(self, text: str) -> dict:
        markers = list(OPC_PART.finditer(text))
        if not markers:
            raise self.error("an OPC text package (.mdl) without any part")
        parts = {}
        for k, m in enumerate(markers):
            name = m.group(1).lstrip("/")
            self.check_member_name(name)
            stop = markers[k + 1].start() if k + 1 < len(markers) else len(text)
            end = OPC_END.search(text, m.end(), stop)
            content = text[m.end() + 1:end.start() if end else stop]
            if _wanted(name) and not m.group(2):
                data = content.encode("utf-8")
                self.count(name, len(data))
                parts[name] = data
        return parts

    # --- XML parts ---

    def xml(self, parts: dict, name: str):
        if name not in parts:
            raise self.error(f"the part {name} is missing")
        try:
            return SafeET.fromstring(parts[name], forbid_dtd=True)
        except defusedxml.DTDForbidden:
            raise self.error(f"{name} declares a DTD (entities or external references), "
                             "which a model file never needs: refused") from None
        except defusedxml.DefusedXmlException as e:
            raise self.error(f"{name} is refused: {type(e).__name__}") from None
        except ParseError as e:
            raise self.error(f"{name} is not well-formed XML ({e})") from None

    def from_parts(self, parts: dict) -> tuple[str, list]:
        diagram = self.xml(parts, "simulink/blockdiagram.xml")
        model = diagram if diagram.tag in ("Model", "Library") else next(
            (e for e in diagram if e.tag in ("Model", "Library")), None)
        if model is None:
            raise self.error("simulink/blockdiagram.xml holds no <Model> or <Library>")
        name = model.get("Name") or self.path.stem
        root = model.find("System")
        if root is None:
            root = self.xml(parts, "simulink/systems/system_root.xml")
        found = []
        pending = [(root, name, ())]
        while pending:
            system, prefix, refs = pending.pop()
            children = []
            for block in system.findall("Block"):
                path = _child_path(prefix, block.get("Name", ""))
                parameters = _xml_parameters(block)
                if _is_library_block(parameters):
                    found.append(Instance(path, parameters))
                inner = block.find("System")
                if inner is not None:
                    children.append((self.subsystem(parts, inner, refs), path,
                                     refs + (inner.get("Ref"),)))
            pending.extend(reversed(children))
        return name, found

    def subsystem(self, parts: dict, element, refs: tuple):
        ref = element.get("Ref")
        if len(refs) >= MAX_NESTING:
            raise self.error(f"subsystems nested more than {MAX_NESTING} deep")
        if ref is None:
            return element
        if not SYSTEM_REF.fullmatch(ref):
            raise self.error(f"the system reference {shown(ref)} is not a system name")
        if ref in refs:
            raise self.error(f"the system {ref} contains itself")
        if ref in self.systems:
            raise self.error(f"the system {ref} is used by more than one subsystem block")
        self.systems.add(ref)
        return self.xml(parts, f"simulink/systems/{ref}.xml")

    # --- classic .mdl ---

    def from_classic(self, text: str) -> tuple[str, list]:
        try:
            tree = mdl_classic.parse(text)
        except mdl_classic.MdlSyntaxError as e:
            raise self.error(f"not a readable .mdl file: {e}") from None
        found = []
        name = self.path.stem
        pending = [(s, None) for s in reversed(tree.children)]
        while pending:
            section, prefix = pending.pop()
            if section.name in ("Model", "Library"):
                name = section.values.get("Name", name)
                prefix = name
            elif section.name == "BlockParameterDefaults":
                continue
            elif section.name == "Block":
                path = _child_path(prefix if prefix is not None else name,
                                   section.values.get("Name", ""))
                if _is_library_block(section.values):
                    found.append(Instance(path, _classic_parameters(section)))
                prefix = path
            pending.extend((s, prefix) for s in reversed(section.children))
        return name, found


def _wanted(name: str) -> bool:
    return name == "simulink/blockdiagram.xml" or (
        name.startswith("simulink/systems/") and name.endswith(".xml"))


def _xml_parameters(block) -> dict:
    """<P Name="k">v</P> of the block, overlaid by those under <InstanceData> (where newer
    releases keep a library link's mask values)."""
    out = {p.get("Name"): p.text or "" for p in block.findall("P")}
    for holder in block.findall("InstanceData"):
        out.update({p.get("Name"): p.text or "" for p in holder.findall("P")})
    return out


def _classic_parameters(block) -> dict:
    out = dict(block.values)
    for holder in block.children:
        if holder.name == "InstanceData":
            out.update(holder.values)
    return out
