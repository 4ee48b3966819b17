"""The re-identification network of the visual baseline (torch; training machines only).

A small VGG-like CNN for ``(N, 3, 128, 64)`` BGR crops in ``[0, 1]``: the colour normalization
is the first operation of the graph, so the exported ONNX model takes the crop as the robot has
it. A stride-2 3x3 stem, then three stages of two 3x3 conv + BN + ReLU (stride 2 on the first of
each; output 8 x 4 cells), global average and max pooling concatenated, a linear projection to
:data:`EMBEDDING_DIM` and a batch-norm "neck" (BNNeck, Luo et al. 2019). About 0.26 M
parameters without the training-only identity classifier.
"""

from __future__ import annotations

import torch
from torch import nn

EMBEDDING_DIM = 128
STAGE_CHANNELS = (24, 48, 64, 96)
#: Per-channel BGR mean and std of the training crops' pixels, in [0, 1] (filled by training
#: statistics; these are round values close to them).
PIXEL_MEAN = (0.45, 0.45, 0.45)
PIXEL_STD = (0.25, 0.25, 0.25)


def _conv(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False),
                         nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class ReidNet(nn.Module):
    """Crops ``(N, 3, 128, 64)`` BGR [0, 1] -> ``(N, EMBEDDING_DIM)`` embeddings (not normalized).

    In training mode :meth:`forward` returns the pre-neck features (for the triplet loss) and
    the class logits (for the identity loss); in eval mode the post-neck embedding.
    """

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, classes: int = 0, channels: tuple[int, ...] = STAGE_CHANNELS) -> None:
        super().__init__()
        self.register_buffer("mean", torch.tensor(PIXEL_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(PIXEL_STD).view(1, 3, 1, 1))
        layers: list[nn.Module] = [_conv(3, channels[0], 2)]
        previous = channels[0]
        for width in channels[1:]:
            layers += [_conv(previous, width, 2), _conv(width, width, 1)]
            previous = width
        self.features = nn.Sequential(*layers)
        self.project = nn.Linear(2 * previous, EMBEDDING_DIM, bias=False)
        self.neck = nn.BatchNorm1d(EMBEDDING_DIM)
        self.neck.bias.requires_grad_(False)
        self.classifier = nn.Linear(EMBEDDING_DIM, classes, bias=False) if classes else None

    def forward(self, crops: torch.Tensor) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        maps = self.features((crops - self.mean) / self.std)
        pooled = torch.cat([maps.mean(dim=(2, 3)), maps.amax(dim=(2, 3))], dim=1)
        features = self.project(pooled)
        embedding = self.neck(features)
        if self.training and self.classifier is not None:
            return features, self.classifier(embedding)
        return embedding
