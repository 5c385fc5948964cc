"""The typed IR of a lowered policy: a Program is a list of Steps, one dataclass per op.

Each step names the ONNX node it came from, its operands (computed tensors by name, or
float32 constants) and its output tensor, holds its parameters as typed fields, and knows
its numpy reference (`reference`, with the c_runtime mirror) and its C (`emit`, calls into
the c_runtime kernels). The reference executor, the C generator and the quantiser all walk
the same steps, so they cannot drift apart.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, ClassVar

import numpy as np
import onnx

if TYPE_CHECKING:
    from quadpilot.export.codegen.context import Context

F32 = np.float32


@dataclass(frozen=True)
class Operand:
    """A step input: a dynamic tensor (by name) or a float32 constant (flat, or one value)."""
    tensor: str | None = None
    const: np.ndarray | None = None


def node_attrs(node: onnx.NodeProto) -> dict:
    """An ONNX node's attributes by name, as Python values."""
    return {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}


Value = Callable[[Operand], np.ndarray]
"""An operand's value in the reference: a batch (N, ...) of a tensor, or the constant."""


@dataclass(frozen=True)
class Step(ABC):
    node: str                       # the ONNX node it came from (for comments and errors)
    inputs: tuple[Operand, ...]
    output: str

    op: ClassVar[str] = ""          # its name in the generated C's comments
    in_place: ClassVar[bool] = False
    """Elementwise: the output may take the buffer of an input of its size that dies here."""

    @property
    def source(self) -> str:
        """The first operand's tensor (the one a unary, dense or copy step reads)."""
        return self.inputs[0].tensor

    def outputs(self) -> tuple[str, ...]:
        """Every tensor the step writes."""
        return (self.output,)

    @abstractmethod
    def reference(self, value: Value) -> np.ndarray:
        """The output batch, with the numpy mirror of the kernels the C calls."""

    @abstractmethod
    def emit(self, ctx: Context) -> list[str]:
        """The C statements of the step."""


@dataclass(frozen=True)
class IntegerStep(ABC):
    """A step of a quantised program's integer core (int8/int16 activations, int32 sums)."""
    node: str
    inputs: tuple[Operand, ...]
    output: str

    in_place: ClassVar[bool] = False

    @property
    def source(self) -> str:
        return self.inputs[0].tensor

    @property
    @abstractmethod
    def op(self) -> str:
        """Its name in the generated C's comments."""

    def outputs(self) -> tuple[str, ...]:
        return (self.output,)

    @abstractmethod
    def reference(self, x: np.ndarray, mode: str) -> np.ndarray:
        """The integer output batch (int64) for the integer input batch x."""

    @abstractmethod
    def emit(self, ctx) -> list[str]:
        """The C statements (ctx: codegen.integer.IntegerContext)."""
