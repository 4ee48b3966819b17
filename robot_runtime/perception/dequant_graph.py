"""Keeping weight-only int8 ONNX models int8 in memory (adapter: uses ``onnx``).

The packaged MiniLM stores each weight as ``int8`` with a float scale and dequantizes it in the
graph (``Cast`` to float, ``Mul`` by the scale). onnxruntime constant-folds those pairs at load,
so every weight sits in memory as float32: 22.5 M parameters, 86 MiB, four times the file. Most
of it (11.7 M parameters) is the token embedding table, of which each inference reads only the
rows of its tokens. :func:`gather_before_dequantize` moves the ``Gather`` of such a table in
front of its dequantization (``Gather`` the int8 rows and their scales, then ``Cast`` and
``Mul``), which computes the same numbers exactly and leaves nothing to fold: the table stays
int8 (11 MiB instead of 45 MiB). :func:`matmuls_to_nbits` turns each ``MatMul`` by such a
weight (one scale per output column) into onnxruntime's ``MatMulNBits`` at 8 bits, which keeps
the weight as bytes: the remaining 10.6 M parameters take 10 MiB instead of 40 MiB.

``MatMulNBits`` computes at :data:`NBITS_ACCURACY` 4: the activations are quantized to int8 in
blocks of 128 along K and multiplied in integers: one sentence as fast as with the float32
weights (9.2 vs 9.6 ms CPU), a batch of 16 slower (8.4 vs 6.1 ms CPU per sentence; the daemon
embeds one sentence at a time). Over 1,000 describer-like sentences the embeddings keep a
cosine of at least 0.99896 to the float32-folded model's (mean 0.99928; the empty text,
``[CLS] [SEP]``, 0.9954; the embedder's parity bound is 0.99).
Level 1 (float32 arithmetic, equal to 2e-7) dequantizes every weight at every inference into
buffers mapped afresh each time: 8 -> 26-59 ms CPU per sentence, too slow for the identity thread
(docs/results.md, "Daemon memory").
"""

from __future__ import annotations

import logging

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

logger = logging.getLogger(__name__)


def _producers(graph: onnx.GraphProto) -> dict[str, onnx.NodeProto]:
    return {output: node for node in graph.node for output in node.output}


def _consumers(graph: onnx.GraphProto) -> dict[str, list[onnx.NodeProto]]:
    consumers: dict[str, list[onnx.NodeProto]] = {}
    for node in graph.node:
        for name in node.input:
            consumers.setdefault(name, []).append(node)
    return consumers


def gather_before_dequantize(model: onnx.ModelProto) -> int:
    """Rewrite, in place, ``Gather(Mul(Cast(q), scale), ids)`` as
    ``Mul(Cast(Gather(q, ids)), Gather(scale, ids))`` on the rows of an int8 table.

    Only rewritten where ``q`` is an int8 initializer, ``scale`` an initializer of one value per
    row (``[rows, 1]``) or a single value, ``Gather`` takes rows (``axis = 0``) and the
    dequantized table feeds nothing else. The results are bit-identical.

    Returns:
        The number of tables rewritten.
    """
    graph = model.graph
    initializers = {t.name: t for t in graph.initializer}
    producers, consumers = _producers(graph), _consumers(graph)
    rewritten = 0
    for gather in [n for n in graph.node if n.op_type == "Gather"]:
        axis = next((a.i for a in gather.attribute if a.name == "axis"), 0)
        mul = producers.get(gather.input[0])
        if axis != 0 or mul is None or mul.op_type != "Mul" \
                or len(consumers.get(mul.output[0], [])) != 1:
            continue
        cast = producers.get(mul.input[0])
        scale = initializers.get(mul.input[1])
        if cast is None or cast.op_type != "Cast" or scale is None \
                or len(consumers.get(cast.output[0], [])) != 1:
            continue
        table = initializers.get(cast.input[0])
        if table is None or table.data_type != TensorProto.INT8 or len(table.dims) != 2:
            continue
        if list(scale.dims) not in ([table.dims[0], 1], [], [1]):
            continue
        _rewrite(graph, gather, cast, mul, per_row=bool(scale.dims) and scale.dims[0] > 1)
        rewritten += 1
    if rewritten:
        logger.info("kept %d int8 embedding table(s) int8 (gathered before dequantizing)",
                    rewritten)
    return rewritten


def _rewrite(graph: onnx.GraphProto, gather: onnx.NodeProto, cast: onnx.NodeProto,
             mul: onnx.NodeProto, *, per_row: bool) -> None:
    table, scale, ids = cast.input[0], mul.input[1], gather.input[1]
    rows_q, rows_f, rows_scale = (f"{gather.output[0]}/{s}" for s in ("rows_q", "rows_f",
                                                                      "rows_scale"))
    new_nodes = [helper.make_node("Gather", [table, ids], [rows_q], axis=0),
                 helper.make_node("Cast", [rows_q], [rows_f],
                                  to=next(a.i for a in cast.attribute if a.name == "to"))]
    if per_row:
        new_nodes.append(helper.make_node("Gather", [scale, ids], [rows_scale], axis=0))
    new_nodes.append(helper.make_node("Mul", [rows_f, rows_scale if per_row else scale],
                                      list(gather.output)))
    for node in (mul, cast):
        graph.node.remove(node)
    position = list(graph.node).index(gather)  # its ids are computed before it
    graph.node.remove(gather)
    for offset, node in enumerate(new_nodes):
        graph.node.insert(position + offset, node)


NBITS_BLOCK = 128  # MatMulNBits block along K (one scale per block: a column's scale repeated)
NBITS_ZERO = 128  # int8 q is stored as the byte q + 128
NBITS_ACCURACY = 4  # onnxruntime's accuracy_level: 4 = int8 activations (see above)


def matmuls_to_nbits(model: onnx.ModelProto, block_size: int = NBITS_BLOCK) -> int:
    """Rewrite, in place, ``MatMul(x, Mul(Cast(q), scale))`` with an int8 ``[K, N]`` weight
    ``q`` and a ``[1, N]`` (or single) scale as ``MatMulNBits(x, ...)`` with 8 bits.

    The weight is stored transposed, in blocks of ``block_size`` along K, as ``q + 128`` with
    zero point 128, each block with its column's scale: the dequantized weight is exactly
    ``q * scale`` (the products are not: see :data:`NBITS_ACCURACY`). Returns the number of
    matrices rewritten.
    """
    graph = model.graph
    initializers = {t.name: t for t in graph.initializer}
    producers, consumers = _producers(graph), _consumers(graph)
    rewritten = 0
    for matmul in [n for n in graph.node if n.op_type == "MatMul"]:
        mul = producers.get(matmul.input[1])
        cast = producers.get(mul.input[0]) if mul is not None and mul.op_type == "Mul" else None
        if cast is None or cast.op_type != "Cast" or mul is None:
            continue
        weight, scale = initializers.get(cast.input[0]), initializers.get(mul.input[1])
        if weight is None or scale is None or weight.data_type != TensorProto.INT8 \
                or len(weight.dims) != 2 or int(np.prod(scale.dims)) not in (1, weight.dims[1]) \
                or len(consumers[mul.output[0]]) != 1 or len(consumers[cast.output[0]]) != 1:
            continue
        q = numpy_helper.to_array(weight)
        column_scale = np.broadcast_to(numpy_helper.to_array(scale).reshape(-1), q.shape[1:])
        inputs = _nbits_initializers(graph, matmul.output[0], q, column_scale, block_size)
        k, n = q.shape
        node = helper.make_node("MatMulNBits", [matmul.input[0], *inputs], list(matmul.output),
                                domain="com.microsoft", K=k, N=n, bits=8,
                                block_size=block_size, accuracy_level=NBITS_ACCURACY)
        graph.node.insert(list(graph.node).index(matmul), node)
        for dead in (matmul, mul, cast):
            graph.node.remove(dead)
        for name in (weight.name, scale.name):
            if name not in consumers or all(c in (mul, cast) for c in consumers[name]):
                graph.initializer.remove(initializers[name])
        rewritten += 1
    if rewritten and not any(o.domain == "com.microsoft" for o in model.opset_import):
        model.opset_import.append(helper.make_opsetid("com.microsoft", 1))
    if rewritten:
        logger.info("kept %d int8 weight matrices int8 (MatMulNBits)", rewritten)
    return rewritten


def _nbits_initializers(graph: onnx.GraphProto, prefix: str, q: np.ndarray,
                        column_scale: np.ndarray, block_size: int) -> list[str]:
    """Add MatMulNBits' packed weight, scales and zero points; return their names."""
    k, n = q.shape
    blocks = -(-k // block_size)
    packed = np.full((n, blocks * block_size), NBITS_ZERO, np.uint8)
    packed[:, :k] = (q.T.astype(np.int16) + NBITS_ZERO).astype(np.uint8)
    tensors = {
        f"{prefix}/nbits_weight": packed.reshape(n, blocks, block_size),
        f"{prefix}/nbits_scales": np.repeat(column_scale.astype(np.float32), blocks),
        f"{prefix}/nbits_zero_points": np.full(n * blocks, NBITS_ZERO, np.uint8),
    }
    graph.initializer.extend(numpy_helper.from_array(a, name) for name, a in tensors.items())
    return list(tensors)
