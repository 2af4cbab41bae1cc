"""
A user's own surface phi(x, y, z) = 0, given as a text expression.

The text is checked before anything evaluates it: its tokens must be numbers, the names x, y, z,
the constants and functions of :data:`FUNCTIONS` and :data:`CONSTANTS`, and the operators
``+ - * / ** ( )``; its syntax tree must then be arithmetic only (numbers, names, unary and
binary operators, calls of the allowed functions with one argument). Its size is bounded before
sympy sees it: at most :data:`MAX_LENGTH` characters and :data:`MAX_NODES` nodes, every number
and every constant part (evaluated here in floating point) at most :data:`MAX_CONSTANT` in
magnitude, and every exponent a constant of magnitude at most :data:`MAX_EXPONENT` (so
``9**9**9`` or ``x**(10**10)`` never reach sympy's exact arithmetic). Only then does sympy's
``parse_expr`` build the expression, with a namespace holding nothing but these names, so no
attribute access, indexing, keyword, lambda, string or unknown name can ever run.

phi, its gradient and its Hessian are differentiated symbolically and compiled to numpy with
``sympy.lambdify`` when the surface is built, and evaluated there at :data:`PROBES`: an
expression that is not finite (``1/(x - x)``), whose compiled derivatives cannot be evaluated,
or that is not finite with its derivatives at any probe point is refused with one line.
``Abs`` is supported: its derivative is ``sign`` and the Dirac delta of its second derivative,
zero away from the kink, is dropped (``Abs(x)**3`` is C2 and exact; ``Abs(x)`` itself has a
ridge where x = 0, which the disk must not cross).

sympy is imported when the first implicit surface is built, not with the package.
"""

from __future__ import annotations

import ast
import io
import math
import re
import tokenize
from typing import Callable, Dict, List, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.surfaces.registry import register_surface
from rolling_disk_ros.core.surfaces.surface import ParameterSpec, Surface

#: The coordinates the expression is written in.
VARIABLES = ('x', 'y', 'z')
#: Functions allowed in the expression (sympy names), each taking one argument.
FUNCTIONS = ('sin', 'cos', 'tan', 'asin', 'acos', 'atan', 'sinh', 'cosh', 'tanh', 'exp', 'log',
             'sqrt', 'Abs')
#: Named constants allowed in the expression.
CONSTANTS = ('pi', 'E')
#: Longest expression accepted [characters].
MAX_LENGTH = 2000
#: Most syntax-tree nodes (numbers, names, operators, calls) accepted: differentiating twice
#: and compiling stays well under a second.
MAX_NODES = 64
#: Most calls and powers nested inside one another (each level multiplies the size of the
#: second derivative).
MAX_NESTING = 6
#: Largest magnitude of a number, and of any part of the expression without x, y, z.
MAX_CONSTANT = 1e12
#: Largest magnitude of an exponent; exponents must be constant (use exp() otherwise).
MAX_EXPONENT = 16.0
#: Points at which the compiled phi, gradient and Hessian are tried when the surface is built.
PROBES = ((0.31, -0.47, 0.53), (1.13, 0.29, -0.61), (-0.83, 0.71, 0.37), (0.23, 1.07, 1.19),
          (-1.31, -0.91, -0.43), (2.03, -1.61, 0.87))
#: Points where |grad phi| is below this are degenerate and refused.
GRADIENT_TOLERANCE = 1e-10

_OPERATORS = frozenset({'+', '-', '*', '/', '**', '(', ')'})
_NUMBER = re.compile(r'(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?')
_SKIPPED = frozenset({tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER})
_NODES = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Call, ast.Name, ast.Constant, ast.Load,
          ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub, ast.UAdd)


def _reject(text: object, why: str) -> InvalidParameterError:
    return InvalidParameterError('phi', text, f'an expression in x, y, z ({why}); numbers, '
                                 f'+ - * / ** ( ), {", ".join(CONSTANTS + FUNCTIONS)}')


_MATH = {name: getattr(math, name) for name in FUNCTIONS if hasattr(math, name)}
_MATH.update({'Abs': abs, 'pi': math.pi, 'E': math.e})
_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b}


def _constant_value(node: ast.AST, text: str) -> object:
    """
    Value of a sub-tree in floating point, or None if it depends on x, y or z.

    Every constant part must be a finite real within MAX_CONSTANT and every exponent a
    constant within MAX_EXPONENT; the walk checks both on the way (children before parents, so
    nothing big is ever computed).
    """
    if isinstance(node, ast.Expression):
        return _constant_value(node.body, text)
    if isinstance(node, ast.Constant):
        value = float(node.value)
    elif isinstance(node, ast.Name):
        if node.id in VARIABLES:
            return None
        value = _MATH[node.id]
    elif isinstance(node, ast.UnaryOp):
        operand = _constant_value(node.operand, text)
        if operand is None:
            return None
        value = -operand if isinstance(node.op, ast.USub) else operand
    elif isinstance(node, ast.Call):
        argument = _constant_value(node.args[0], text)
        if argument is None:
            return None
        value = _evaluate(lambda: _MATH[node.func.id](argument), text)
    else:
        left = _constant_value(node.left, text)
        right = _constant_value(node.right, text)
        bounded = right is not None and abs(right) <= MAX_EXPONENT
        if isinstance(node.op, ast.Pow) and not bounded:
            raise _reject(text, f'every exponent must be a number within +-{MAX_EXPONENT:g}; '
                          'use exp() for others')
        if left is None or right is None:
            return None
        value = _evaluate(lambda: _BINARY[type(node.op)](left, right), text)
    if not (isinstance(value, float) and math.isfinite(value)
            and abs(value) <= MAX_CONSTANT):
        raise _reject(text, f'every number and constant part must be real, finite and within '
                      f'+-{MAX_CONSTANT:g}, not {value!r}')
    return value


def _nesting(node: ast.AST) -> int:
    """Deepest nesting of calls and powers in a checked syntax tree."""
    inner = max((_nesting(child) for child in ast.iter_child_nodes(node)), default=0)
    nested = isinstance(node, ast.Call) or (isinstance(node, ast.BinOp)
                                            and isinstance(node.op, ast.Pow))
    return inner + nested


def _evaluate(function: Callable[[], object], text: str) -> object:
    try:
        return function()
    except (ArithmeticError, ValueError) as error:
        raise _reject(text, f'a constant part cannot be evaluated: {error}') from None


def check_expression(text: object) -> str:
    """
    Return ``text`` stripped if it is a safe arithmetic expression in x, y, z.

    Raises
    ------
    InvalidParameterError
        Naming the first offending token or construct; nothing of ``text`` is evaluated.

    """
    if not isinstance(text, str) or not text.strip():
        raise _reject(text, 'a non-empty text')
    text = text.strip()
    if len(text) > MAX_LENGTH:
        raise _reject(text[:40] + '...', f'at most {MAX_LENGTH} characters')
    if '\n' in text or '\r' in text:
        raise _reject(text, 'one line')
    names = set(VARIABLES + FUNCTIONS + CONSTANTS)
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError) as error:
        raise _reject(text, f'cannot be read: {error}') from None
    for token in tokens:
        if token.type in _SKIPPED:
            continue
        if token.type == tokenize.NAME and token.string in names:
            continue
        if token.type == tokenize.NUMBER and _NUMBER.fullmatch(token.string):
            continue
        if token.type == tokenize.OP and token.string in _OPERATORS:
            continue
        hint = '; use ** for powers' if token.string == '^' else ''
        raise _reject(text, f'{token.string!r} is not allowed{hint}')
    try:
        tree = ast.parse(text, mode='eval')
    except SyntaxError as error:
        raise _reject(text, f'syntax error: {error.msg}') from None
    except (RecursionError, MemoryError):
        raise _reject(text, 'nested too deeply') from None
    nodes = list(ast.walk(tree))
    size = sum(isinstance(node, (ast.BinOp, ast.UnaryOp, ast.Call, ast.Name, ast.Constant))
               for node in nodes)
    if size > MAX_NODES:
        raise _reject(text, f'at most {MAX_NODES} numbers, names and operations, not {size}')
    for node in nodes:
        if not isinstance(node, _NODES):
            raise _reject(text, f'{type(node).__name__} is not allowed')
        if isinstance(node, ast.Call):
            if (not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS
                    or node.keywords or len(node.args) != 1):
                raise _reject(text, 'only calls f(argument) of the allowed functions')
        elif isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise _reject(text, f'{node.value!r} is not a real number')
    called = {node.func.id for node in nodes if isinstance(node, ast.Call)}
    for node in nodes:
        if isinstance(node, ast.Name) and node.id in FUNCTIONS and node.id not in called:
            raise _reject(text, f'{node.id} must be called')
    if _nesting(tree) > MAX_NESTING:
        raise _reject(text, f'at most {MAX_NESTING} calls and powers nested in one another')
    _constant_value(tree, text)
    return text


def _compile(text: str) -> Tuple[Callable, Callable, Callable, List[bool]]:
    """
    Parse a checked expression; return numpy functions phi, grad, Hessian and dependence.

    Raises
    ------
    InvalidParameterError
        The expression or a derivative is not finite (zoo, nan, oo), or the compiled functions
        cannot be evaluated at :data:`PROBES` or are not finite at any of them.

    """
    import sympy
    from sympy.parsing.sympy_parser import parse_expr, standard_transformations

    symbols = sympy.symbols(VARIABLES, real=True)
    local = dict(zip(VARIABLES, symbols))
    local.update({name: getattr(sympy, name) for name in FUNCTIONS + CONSTANTS})
    namespace = {'Integer': sympy.Integer, 'Float': sympy.Float, 'Rational': sympy.Rational,
                 'Symbol': sympy.Symbol, '__builtins__': {}}
    not_finite = (sympy.zoo, sympy.nan, sympy.oo, -sympy.oo, sympy.AccumBounds, sympy.I)
    try:
        expression = parse_expr(text, local_dict=local, global_dict=namespace,
                                transformations=standard_transformations)
        gradient = [sympy.diff(expression, s) for s in symbols]
        # Abs: d sign(u) / du = 2 DiracDelta(u), zero away from the kink u = 0.
        hessian = [sympy.diff(g, s).replace(sympy.DiracDelta, lambda *args: sympy.S.Zero)
                   for g in gradient for s in symbols]
        for part in [expression] + gradient + hessian:
            if part.has(*not_finite):
                raise _reject(text, f'{part} is not finite and real')
        depends = [bool(g.free_symbols) or g != 0 for g in gradient]
        functions = (sympy.lambdify(symbols, expression, 'numpy'),
                     sympy.lambdify(symbols, gradient, 'numpy'),
                     sympy.lambdify(symbols, hessian, 'numpy'))
    except InvalidParameterError:
        raise
    except Exception as error:  # noqa: B902 - whatever sympy raises on a checked text is refused
        raise _reject(text, f'its derivatives cannot be compiled '
                      f'({type(error).__name__}: {error})') from None
    _probe(text, *functions)
    return functions + (depends,)


def _probe(text: str, phi: Callable, gradient: Callable, hessian: Callable) -> None:
    """Evaluate the compiled functions at PROBES; refuse what fails or is never finite."""
    points = np.array(PROBES)
    try:
        with np.errstate(all='ignore'):
            raw = [phi(*points.T)] + list(gradient(*points.T)) + list(hessian(*points.T))
    except Exception as error:  # noqa: B902 - whatever the compiled code raises is refused
        raise _reject(text, f'its derivatives cannot be evaluated '
                      f'({type(error).__name__}: {error})') from None
    if any(np.iscomplexobj(value) for value in raw):
        raise _reject(text, 'it or its derivatives take complex values')
    values = np.column_stack([np.broadcast_to(np.asarray(value, dtype=float), len(points))
                              for value in raw])
    finite = np.isfinite(values)
    if not np.any(np.all(finite, axis=1)):
        raise _reject(text, 'phi, its gradient and Hessian are not finite at any of the probe '
                      f'points {list(PROBES)}')
    if np.any(finite[:, 0] & ~np.all(finite, axis=1)):
        raise _reject(text, 'its derivatives are not finite where phi is')


def _components(function: Callable, x: np.ndarray, count: int) -> np.ndarray:
    """Evaluate a compiled list of ``count`` expressions at points (..., 3): shape (..., count)."""
    x = np.asarray(x, dtype=float)
    values = function(x[..., 0], x[..., 1], x[..., 2])
    out = np.empty(x.shape[:-1] + (count,))
    for i, value in enumerate(values):
        # Broadcasts constants; a complex value is a TypeError (as np.asarray(..., float)).
        np.copyto(out[..., i], value, casting='same_kind')
    return out


@register_surface
class Implicit(Surface):
    """
    The surface phi(x, y, z) = 0 for an expression ``phi`` (see :func:`check_expression`).

    Derivatives are exact (symbolic). Geodesics come from the numerical solver. Points where
    the gradient vanishes (within :data:`GRADIENT_TOLERANCE`) are refused by :meth:`project`,
    so a start or goal there is rejected when the plan or the node starts.
    """

    kind = 'implicit'
    parameters = (
        ParameterSpec('phi', 'x**2 + y**2/4 + z**2 - 1',
                      'phi(x, y, z) with M = {phi = 0}: numbers, x, y, z, + - * / ** ( ), '
                      + ', '.join(CONSTANTS + FUNCTIONS), unit=''),
    )

    def __init__(self, phi: str = 'x**2 + y**2/4 + z**2 - 1') -> None:
        self.expression = check_expression(phi)
        self._phi, self._gradient, self._hessian, depends = _compile(self.expression)
        if not any(depends):
            raise _reject(phi, 'it must depend on x, y or z')

    def describe(self) -> Dict[str, object]:
        """Return the kind and the expression."""
        return {'kind': self.kind, 'phi': self.expression}

    def phi(self, x: np.ndarray) -> np.ndarray:
        """Evaluate phi at points (..., 3); returns shape (...)."""
        return _components(lambda *c: [self._phi(*c)], x, 1)[..., 0]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Return grad phi at points (..., 3), shape (..., 3)."""
        return _components(self._gradient, x, 3)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Hessian at one point, shape (3, 3)."""
        return self.hessians(x)

    def hessians(self, x: np.ndarray) -> np.ndarray:
        """Hessians at points (..., 3), shape (..., 3, 3)."""
        h = _components(self._hessian, x, 9)
        return h.reshape(h.shape[:-1] + (3, 3))

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """v^T H v at points (..., 3) from the compiled Hessian entries, shape (...)."""
        x, v = np.asarray(x, dtype=float), np.asarray(v, dtype=float)
        h = self._hessian(x[..., 0], x[..., 1], x[..., 2])
        total = np.zeros(np.broadcast(x[..., 0], v[..., 0]).shape)
        # The Hessian is symmetric: the diagonal once, the upper triangle twice; entries that
        # are the constant 0 (lambdify returns them as numbers) are skipped.
        for i, j, weight in ((0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0), (0, 1, 2.0), (0, 2, 2.0),
                             (1, 2, 2.0)):
            entry = h[3 * i + j]
            if not (np.isscalar(entry) and entry == 0):
                total = total + (weight * entry) * (v[..., i] * v[..., j])
        return total

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return grad phi and v^T H v at one point, the compiled expressions on floats."""
        g0, g1, g2 = self._gradient(x[0], x[1], x[2])
        h = self._hessian(x[0], x[1], x[2])
        q = sum(h[3 * i + j] * v[i] * v[j] for i in range(3) for j in range(3))
        return float(g0), float(g1), float(g2), float(q)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Newton projection onto M; PlanningError where grad phi vanishes."""
        x = np.asarray(x, dtype=float)
        self._check_regular(x)
        y = super().project(x)
        self._check_regular(y)
        return y

    def _check_regular(self, x: np.ndarray) -> None:
        g = self.gradient(x)
        if not float(np.linalg.norm(g)) > GRADIENT_TOLERANCE:
            raise PlanningError(f'the gradient of phi = {self.expression} vanishes at '
                                f'{np.round(x, 9).tolist()}: not a regular point of the surface')
