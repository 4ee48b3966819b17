"""Natural-language queries over the cluster store: ranking (``engine``), the local Unix-socket
JSON server (``server``, ``service``) and its client (``client``)."""
