"""Rendering: offscreen frames of the env's episodes, videos and figures (MuJoCo's renderer)."""
