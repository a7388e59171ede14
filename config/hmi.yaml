# rcp_hmi's config: where it serves the page, the gateway addresses the page may choose between, who may open it,
# and its limits. Read by rcp_hmi through its `hmi_config` ROS parameter (config/params.yaml) or `--hmi-config
# FILE`. Every key is optional (the built-in defaults are exactly this file); an unknown key is an error.
listen: 127.0.0.1:8047          # `--listen ADDR` overrides it (tests use a free port)
# The only RCP addresses the HMI connects to; the page chooses between them. Anything else is refused.
gateway: 127.0.0.1:4748         # the relay's delayed port, the page's default; `--rcp ADDR` overrides it
gateway_direct: 127.0.0.1:4747  # the gateway's own port, without the link delay (`--direct` offers it first)
# Pages of these origins may open the WebSocket besides the HMI's own (http://127.0.0.1:8047 and
# http://localhost:8047 on loopback), e.g. a reverse proxy's https://hmi.example.org.
allowed_origins: []
# The access token every request needs (logged at start as http://127.0.0.1:8047/?token=<token>): from
# `--token-file FILE`, else RCP_HMI_TOKEN, else this file (relative to this folder); null: a random one per run.
token_file: null
# The operator secret the HMI sends when the page gives none, so that nobody types it into a browser:
# RCP_HMI_SECRET, else this file (relative to this folder); null: the operator types it.
secret_file: null
max_connections: 8              # pages open at once; one more gets HTTP 503
max_message_bytes: 65536        # largest WebSocket message a page may send
# Set, gateway and gateway_direct are TLS ports (e.g. 127.0.0.1:4750, the relay's delayed TLS port, and
# 127.0.0.1:4749, the gateway's), spoken to with these files (relative to this folder):
# gateway_tls: { ca: ca.pem, cert: hmi.pem, key: hmi.key }    (cert and key only for a gateway that asks)
gateway_tls: null
