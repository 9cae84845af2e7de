"""Replay video: the OpenGL backend, camera paths, overlays and annotation, frame pipe, MP4 encoding."""
