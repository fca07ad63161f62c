# expect: a study file must be a mapping
- just
- a list
