"""SFE display server: FastAPI app, runtime loop, WebSocket broadcast and the `sfe` CLI."""
