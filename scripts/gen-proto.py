#!/usr/bin/env python3
"""Generates src/service/proto.rs (prost derive structs + serde) from proto/singulate.proto.

No protoc needed. Supports the subset the .proto uses: scalar, repeated, optional and
message fields. Usage: python3 scripts/gen-proto.py > src/service/proto.rs && cargo fmt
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
for name, body in msgs:
    out += ['#[derive(Clone, PartialEq, ::prost::Message, Serialize, Deserialize)]',
            '#[serde(default, deny_unknown_fields)]', f'pub struct {name} {{']
    fields = []
    for line in body.strip().split('\n'):
        line = line.split('//')[0].strip()
        if not line:
            continue
        lab, ty, fname, tag = re.match(r'(repeated |optional )?(\w+) (\w+) = (\d+);', line).groups()
        lab = (lab or '').strip()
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
sys.stdout.write('\n'.join(out))
