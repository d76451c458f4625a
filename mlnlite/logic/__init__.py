"""First-order logic: the syntax tree, the model, and conversion to clauses."""
