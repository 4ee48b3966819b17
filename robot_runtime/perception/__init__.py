"""Per-robot perception stages: detection, tracking, key frames, describers, text embeddings.

Adapters (onnxruntime, cv2) live in their own modules (``detector.py``, ``embedder.py``,
``quantize.py``); the math in pure ones (``yolo.py``, ``tracking/``). Import what you need from the
submodules; this package imports nothing heavy.
"""
