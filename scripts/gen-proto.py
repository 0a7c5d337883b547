#!/usr/bin/env python3
"""Generates src/service/proto.rs (prost derive structs + serde) from proto/singulate.proto.

No protoc needed. Supports the subset the .proto uses: scalar, repeated, optional and
message fields. Usage: python3 scripts/gen-proto.py > src/service/proto.rs && cargo fmt
       python3 scripts/gen-proto.py --fdset proto/singulate.fdset   (the FileDescriptorSet)
"""
import re, sys, pathlib
src = (pathlib.Path(__file__).parent.parent / "proto" / "singulate.proto").read_text()
msgs = re.findall(r'message (\w+) \{(.*?)\n\}', src, re.S)
rt = {'uint32': 'u32', 'uint64': 'u64', 'double': 'f64', 'string': 'String', 'bool': 'bool'}
out = ['//! Wire messages of `proto/singulate.proto` (package `singulate.v1`) as prost types with',
       '//! serde for the JSON encoding. Generated from the .proto by `scripts/gen-proto.py`',
       '//! (prost derive attributes, field for field); regenerate after editing the .proto:',
       '//! `python3 scripts/gen-proto.py > src/service/proto.rs && cargo fmt`.',
       '#![allow(missing_docs)]', '', 'use serde::{Deserialize, Serialize};', '',
       '/// Schema version carried in every header.', 'pub const SCHEMA_VERSION: u32 = 1;', '',
       '/// The fields a message has (tag and name), for strict decoding: a payload with any',
       '/// other field is refused, naming it.',
       'pub trait Fields {',
       '    /// (tag, name) of every field.',
       '    const FIELDS: &\'static [(u32, &\'static str)];',
       '}', '']


def fields_of(body):
    """(label, type, name, tag) of every field of a message body ('' label: singular)."""
    for line in body.strip().split('\n'):
        line = line.split('//')[0].strip()
        if line:
            lab, ty, fname, tag = re.match(r'(repeated |optional )?(\w+) (\w+) = (\d+);', line).groups()
            yield (lab or '').strip(), ty, fname, tag


for name, body in msgs:
    out += ['#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]',
            '#[serde(default, deny_unknown_fields)]', f'pub struct {name} {{']
    fields = []
    for lab, ty, fname, tag in fields_of(body):
        fields.append((tag, fname))
        if ty in rt:
            r = rt[ty]
            if lab == 'repeated':
                out += [f'    #[prost({ty}, repeated, tag = "{tag}")]', f'    pub {fname}: Vec<{r}>,']
            elif lab == 'optional':
                out += [f'    #[prost({ty}, optional, tag = "{tag}")]', f'    pub {fname}: Option<{r}>,']
            else:
                out += [f'    #[prost({ty}, tag = "{tag}")]', f'    pub {fname}: {r},']
        elif lab == 'repeated':
            out += [f'    #[prost(message, repeated, tag = "{tag}")]', f'    pub {fname}: Vec<{ty}>,']
        else:
            out += [f'    #[prost(message, optional, tag = "{tag}")]', f'    pub {fname}: Option<{ty}>,']
    out += ['}', '', f'impl Fields for {name} {{',
            '    const FIELDS: &\'static [(u32, &\'static str)] = &[' +
            ', '.join(f'({t}, "{f}")' for t, f in fields) + '];', '}', '']
if len(sys.argv) == 1:
    sys.stdout.write('\n'.join(out))


# --- The FileDescriptorSet of the .proto (for MCAP recordings: any MCAP tool decodes their
# channels with it). `python3 scripts/gen-proto.py --fdset proto/singulate.fdset` writes it;
# hand-encoded from descriptor.proto's field numbers, so no protoc is needed.
def _varint(n):
    b = bytearray()
    while True:
        x = n & 0x7F
        n >>= 7
        b.append(x | (0x80 if n else 0))
        if not n:
            return bytes(b)


def _field(tag, wt, payload):
    key = _varint((tag << 3) | wt)
    if wt == 0:
        return key + _varint(payload)
    return key + _varint(len(payload)) + payload


def _str(tag, s):
    return _field(tag, 2, s.encode())


def fdset():
    types = {'double': 1, 'uint64': 4, 'uint32': 13, 'bool': 8, 'string': 9}
    pkg = re.search(r'package ([\w.]+);', src).group(1)
    file = _str(1, 'singulate.proto') + _str(2, pkg)
    for name, body in msgs:
        m = _str(1, name)
        oneofs = []
        for lab, ty, fname, tag in fields_of(body):
            f = _str(1, fname) + _field(3, 0, int(tag))
            f += _field(4, 0, 3 if lab == 'repeated' else 1)
            if ty in types:
                f += _field(5, 0, types[ty])
            else:
                f += _field(5, 0, 11) + _str(6, f'.{pkg}.{ty}')
            f += _str(10, re.sub(r'_(\w)', lambda g: g.group(1).upper(), fname))
            if lab == 'optional':
                f += _field(9, 0, len(oneofs)) + _field(17, 0, 1)
                oneofs.append('_' + fname)
            m += _field(2, 2, f)
        for o in oneofs:
            m += _field(8, 2, _str(1, o))
        file += _field(4, 2, m)
    file += _str(12, 'proto3')
    return _field(1, 2, file)


if len(sys.argv) == 3 and sys.argv[1] == '--fdset':
    pathlib.Path(sys.argv[2]).write_bytes(fdset())
