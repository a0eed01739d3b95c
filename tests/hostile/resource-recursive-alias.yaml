# expect-field: name
# expect: nested deeper
name: &a [*a]
