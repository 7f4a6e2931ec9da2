"""The .mdl language front end: grammar, parser to a typed AST, class loader, diagnostics."""
