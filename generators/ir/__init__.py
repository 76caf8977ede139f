"""The intermediate representation: nodes, the builder, the walker, the evaluator, counting,
the parameter passes and the select lowering. Printers walk these nodes; nothing here knows a
language.

Evaluation order is the tree's order: ``a + b + c`` is ``(a + b) + c`` and no pass reassociates.
"""
from generators.ir.builder import (Builder, both, eq, either, fabs, fmax, fmin, fresh_names,
                                   lift_bool, ne, select, sqrt)
from generators.ir.count import count_ops
from generators.ir.evaluate import Evaluator
from generators.ir.interface import Group, Interface, Quote, RuleText, WarningText
from generators.ir.fold import fold_constants, fold_params, hoist_derived
from generators.ir.lower import SelectLowering
from generators.ir.nodes import (BOOLEAN, NATIVE, ArgRef, Array, Assign, BinOp, Call, Compare,
                                 Const, Expr, Function, If, Kernel, Leaf, Logic, Loop, Module,
                                 Neg, Param, Select, Stmt, Var, lift, literal)
from generators.ir.walk import (arrays_read, assigned_slots, assignment_counts, calls_in,
                                children, locals_of, loop_depth, map_blocks, map_body, map_expr,
                                map_statements, natives_in, parts, rebuild, slot, vars_read,
                                walk_body, walk_expr, walk_statements)
