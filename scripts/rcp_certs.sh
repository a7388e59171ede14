#!/usr/bin/env bash
# Certificates for RCP over TLS, made with openssl alone (README, "RCP over TLS"):
#   rcp_certs.sh ca      DIR               a CA (DIR/ca.pem, DIR/ca.key) and its empty CRL (DIR/crl.pem)
#   rcp_certs.sh gateway DIR [HOST...]     the gateway's certificate for 127.0.0.1, localhost and each HOST
#   rcp_certs.sh client  DIR NAME          an operator's certificate, subject CN=NAME,O=RCP operators
#   rcp_certs.sh revoke  DIR NAME          revokes NAME's certificate and rewrites DIR/crl.pem
# Keys are P-256, certificates valid for DAYS days (default 825). The gateway re-reads crl.pem when it changes.
set -euo pipefail
days=${DAYS:-825}
usage() { sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
[ $# -ge 2 ] || usage
what=$1 dir=$2
shift 2
mkdir -p "$dir"
cd "$dir"

# The CA's bookkeeping for revocation: openssl ca's database, and a v2 CRL with a number and the CA's key id
# (rustls' webpki reads only those).
ca_conf() {
    cat > ca.cnf <<'CNF'
[ca]
default_ca = rcp
[rcp]
database = ca.index
serial = ca.serial
crlnumber = ca.crlnumber
crl_extensions = crl_ext
default_md = sha256
default_crl_days = 30
policy = any
[any]
commonName = supplied
[crl_ext]
authorityKeyIdentifier = keyid:always
CNF
}

gencrl() {
    ca_conf
    openssl ca -config ca.cnf -keyfile ca.key -cert ca.pem -gencrl -out crl.pem.new 2>/dev/null
    mv crl.pem.new crl.pem    # renamed into place: the gateway never reads half a CRL
}

leaf() { # NAME SUBJECT EXTENSIONS
    openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -keyout "$1.key" -out "$1.csr" -subj "$2" 2>/dev/null
    printf '%b\n' "$3" > "$1.ext"
    openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -set_serial "0x$(openssl rand -hex 8)" -days "$days" \
        -extfile "$1.ext" -out "$1.pem" 2>/dev/null
    rm -f "$1.csr" "$1.ext"
    chmod 600 "$1.key"
}

case $what in
ca)
    openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -keyout ca.key -out ca.pem -days "$days" \
        -subj "/CN=RCP mission CA" -addext basicConstraints=critical,CA:TRUE \
        -addext keyUsage=critical,keyCertSign,cRLSign 2>/dev/null
    chmod 600 ca.key
    : > ca.index
    echo 01 > ca.crlnumber
    gencrl
    echo "$dir/ca.pem (CA), $dir/crl.pem (its CRL)"
    ;;
gateway)
    san="IP:127.0.0.1,DNS:localhost"
    for host in "$@"; do
        if [[ $host =~ ^[0-9.]+$ || $host == *:* ]]; then san="$san,IP:$host"; else san="$san,DNS:$host"; fi
    done
    leaf gateway "/CN=rcp_gateway" "subjectAltName=$san\nextendedKeyUsage=serverAuth"
    echo "$dir/gateway.pem for $san"
    ;;
client)
    [ $# -eq 1 ] || usage
    leaf "$1" "/O=RCP operators/CN=$1" "extendedKeyUsage=clientAuth"
    echo "$dir/$1.pem, subject $(openssl x509 -in "$1.pem" -noout -subject -nameopt RFC2253 | sed 's/^subject=//')"
    ;;
revoke)
    [ $# -eq 1 ] || usage
    ca_conf
    openssl ca -config ca.cnf -keyfile ca.key -cert ca.pem -revoke "$1.pem" 2>/dev/null
    gencrl
    echo "$1 revoked in $dir/crl.pem"
    ;;
*)
    usage
    ;;
esac
