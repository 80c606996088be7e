"""HydM application layer: REST API (FastAPI), browser viewer (viser) and CLI over ``hydm_core``."""
