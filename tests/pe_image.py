"""A small reader of Windows PE images (DLLs): machine, export and import tables.

Enough of the PE/COFF format (Microsoft's "PE Format" specification) to list what a DLL exports
and which DLLs it imports from, without Windows and without binutils."""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

IMAGE_FILE_MACHINE_AMD64 = 0x8664
IMAGE_FILE_DLL = 0x2000
PE32_PLUS = 0x20B


@dataclass
class Section:
    name: str
    virtual_address: int
    virtual_size: int
    raw_size: int
    raw_pointer: int


@dataclass
class PEImage:
    machine: int
    characteristics: int
    magic: int
    sections: list[Section]
    dll_name: str | None = None
    exports: list[str] = field(default_factory=list)        # in the order of the name table
    export_ordinals: dict[str, int] = field(default_factory=dict)
    forwarded: list[str] = field(default_factory=list)
    imports: dict[str, list[str]] = field(default_factory=dict)  # DLL -> imported names

    @property
    def is_dll(self) -> bool:
        return bool(self.characteristics & IMAGE_FILE_DLL)


class PEError(ValueError):
    pass


def _cstring(data: bytes, offset: int) -> str:
    end = data.index(b"\0", offset)
    return data[offset:end].decode("ascii")


def read_pe(path: str | Path) -> PEImage:
    data = Path(path).read_bytes()
    if data[:2] != b"MZ":
        raise PEError(f"{path}: no MZ header")
    (pe_offset,) = struct.unpack_from("<I", data, 0x3C)
    if data[pe_offset:pe_offset + 4] != b"PE\0\0":
        raise PEError(f"{path}: no PE signature at {pe_offset:#x}")
    coff = pe_offset + 4
    machine, n_sections, _, _, _, opt_size, characteristics = struct.unpack_from("<HHIIIHH",
                                                                                 data, coff)
    opt = coff + 20
    (magic,) = struct.unpack_from("<H", data, opt)
    if magic != PE32_PLUS:
        raise PEError(f"{path}: optional header magic {magic:#x}, not PE32+ (0x20b)")
    (n_dirs,) = struct.unpack_from("<I", data, opt + 108)
    dirs = [struct.unpack_from("<II", data, opt + 112 + 8 * i) for i in range(n_dirs)]
    sections = []
    for i in range(n_sections):
        base = opt + opt_size + 40 * i
        name = data[base:base + 8].rstrip(b"\0").decode("ascii", "replace")
        vsize, va, rsize, rptr = struct.unpack_from("<IIII", data, base + 8)
        sections.append(Section(name, va, vsize, rsize, rptr))

    def offset(rva: int) -> int:
        for s in sections:
            if s.virtual_address <= rva < s.virtual_address + max(s.virtual_size, s.raw_size):
                return rva - s.virtual_address + s.raw_pointer
        raise PEError(f"{path}: RVA {rva:#x} is in no section")

    image = PEImage(machine, characteristics, magic, sections)
    if n_dirs > 0 and dirs[0][0]:
        exp_rva, exp_size = dirs[0]
        e = offset(exp_rva)
        (_, _, _, _, name_rva, ordinal_base, n_functions, n_names, functions_rva, names_rva,
         ordinals_rva) = struct.unpack_from("<IIHHIIIIIII", data, e)
        image.dll_name = _cstring(data, offset(name_rva))
        names = struct.unpack_from(f"<{n_names}I", data, offset(names_rva))
        ordinals = struct.unpack_from(f"<{n_names}H", data, offset(ordinals_rva))
        functions = struct.unpack_from(f"<{n_functions}I", data, offset(functions_rva))
        for name_rva, index in zip(names, ordinals):
            name = _cstring(data, offset(name_rva))
            image.exports.append(name)
            image.export_ordinals[name] = ordinal_base + index
            if exp_rva <= functions[index] < exp_rva + exp_size:
                image.forwarded.append(name)  # the "address" is a forwarder string
    if n_dirs > 1 and dirs[1][0]:
        d = offset(dirs[1][0])
        while True:
            lookup_rva, _, _, name_rva, thunk_rva = struct.unpack_from("<IIIII", data, d)
            if not (lookup_rva or name_rva or thunk_rva):
                break
            dll = _cstring(data, offset(name_rva))
            names: list[str] = []
            t = offset(lookup_rva or thunk_rva)
            while True:
                (entry,) = struct.unpack_from("<Q", data, t)
                if entry == 0:
                    break
                if entry & (1 << 63):
                    names.append(f"#{entry & 0xFFFF}")
                else:
                    names.append(_cstring(data, offset(entry & 0x7FFFFFFF) + 2))
                t += 8
            image.imports[dll] = names
            d += 20
    return image
