#!/usr/bin/env bash
# Makes a throw-away certificate authority and certificates for Zenoh's TLS transport
# (docs/tls.md): ca.pem/ca.key, the daemon's server.pem/server.key (localhost, 127.0.0.1),
# client certificates operator.pem/viewer.pem (their common names are the identities the
# ACL sees with mutual TLS), and a second, unrelated CA (rogue-ca.pem) with a client
# rogue.pem, for refusal tests. Valid for 2 days. Usage: scripts/make-test-ca.sh DIR
set -euo pipefail
dir=${1:?usage: make-test-ca.sh DIR}
mkdir -p "$dir" && cd "$dir"
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1.key" 2>/dev/null; }
ca() { # name, common name
  key "$1"
  openssl req -x509 -new -key "$1.key" -out "$1.pem" -days 2 -subj "/CN=$2" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
}
leaf() { # name, common name, CA name, extensions
  key "$1"
  openssl req -new -key "$1.key" -out "$1.csr" -subj "/CN=$2" 2>/dev/null
  printf '%s\n' "$4" > "$1.ext"
  openssl x509 -req -in "$1.csr" -CA "$3.pem" -CAkey "$3.key" -CAcreateserial -out "$1.pem" \
    -days 2 -extfile "$1.ext" 2>/dev/null
  rm -f "$1.csr" "$1.ext"
}
client_ext='basicConstraints=CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=clientAuth'
ca ca singulate-test-ca
leaf server localhost ca 'basicConstraints=CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=serverAuth
subjectAltName=DNS:localhost,IP:127.0.0.1'
leaf operator operator ca "$client_ext"
leaf viewer viewer ca "$client_ext"
ca rogue-ca rogue-ca
leaf rogue operator rogue-ca "$client_ext"
echo "certificates in $dir: ca.pem server.pem operator.pem viewer.pem rogue-ca.pem rogue.pem"
