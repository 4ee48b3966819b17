"""MiniLM sentence embedder: parity with an independent fp32 reference, batching, edge cases."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot_runtime.config.embedder import EmbedderConfig
from robot_runtime.perception.embedder import MiniLmEmbedder
from tdsp_core.errors import InputError, ModelError

FIXTURE = Path(__file__).parent / "fixtures" / "minilm_reference.npz"


@pytest.fixture(scope="module")
def embedder() -> MiniLmEmbedder:
    return MiniLmEmbedder.from_config(EmbedderConfig())


@pytest.fixture(scope="module")
def reference() -> tuple[list[str], np.ndarray]:
    data = np.load(FIXTURE)
    return [str(s) for s in data["sentences"]], data["vectors"]


def test_int8_matches_the_fp32_reference(embedder, reference) -> None:
    sentences, vectors = reference
    got = embedder.embed(sentences)
    cosines = (got * vectors).sum(axis=1)
    assert cosines.min() >= 0.99, dict(zip(sentences, cosines.round(4), strict=True))


def test_reference_is_not_trivially_similar(reference) -> None:
    _, vectors = reference
    similarity = vectors @ vectors.T
    off_diagonal = similarity[~np.eye(len(vectors), dtype=bool)]
    assert off_diagonal.max() < 0.95  # so a 0.99 cosine really singles out the right sentence


def test_shape_dtype_norm_and_order(embedder, reference) -> None:
    sentences, _ = reference
    got = embedder.embed(sentences)
    assert got.shape == (len(sentences), 384) and got.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-5)
    one_by_one = np.stack([embedder.embed([s])[0] for s in sentences])
    # Batched and alone, a sentence's vector is the same one (other sentences are < 0.95 away).
    # Not bit-equal: the int8 kernels round a padded batch differently (0.99982 once, in a
    # fresh clone's full suite with the same model file, 2026-12-25; > 0.9999 otherwise).
    assert (one_by_one * got).sum(axis=1).min() > 0.999


def test_small_batches_keep_the_order(reference) -> None:
    sentences, vectors = reference
    small = MiniLmEmbedder(batch_size=3)
    assert ((small.embed(sentences) * vectors).sum(axis=1)).min() >= 0.99


def test_empty_list_and_blank_strings(embedder) -> None:
    assert embedder.embed([]).shape == (0, 384)
    blank = embedder.embed(["", "   ", "\n\t"])
    np.testing.assert_allclose(np.linalg.norm(blank, axis=1), 1.0, atol=1e-5)
    assert np.isfinite(blank).all()


def test_long_text_is_truncated_not_rejected() -> None:
    short_cap = MiniLmEmbedder(max_tokens=16)
    words = "a woman in a red shirt and blue jeans walking past the booth " * 40
    long_vector = short_cap.embed([words])
    assert long_vector.shape == (1, 384)
    same_prefix = short_cap.embed([words[:400]])
    assert float(long_vector[0] @ same_prefix[0]) > 0.999


def test_paraphrases_are_closer_than_different_people(embedder) -> None:
    a, b, c = embedder.embed([
        "A woman in a red t-shirt and blue jeans.",
        "lady wearing a red tee with blue denim trousers",
        "An old man in a long black coat and a grey hat.",
    ])
    assert a @ b > a @ c + 0.2


@pytest.mark.parametrize("texts", ["one string", [1, 2], ["ok", None]])
def test_non_strings_are_input_errors(embedder, texts) -> None:
    with pytest.raises(InputError):
        embedder.embed(texts)


def test_bad_model_files_are_model_errors(tmp_path: Path) -> None:
    garbage = tmp_path / "model.onnx"
    garbage.write_bytes(b"junk")
    with pytest.raises(ModelError):
        MiniLmEmbedder(garbage)
    with pytest.raises(ModelError):
        MiniLmEmbedder(tokenizer_path=garbage)
