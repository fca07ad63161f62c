# expect: not valid YAML
# a Python tag is never executed: safe loading refuses it
study: !!python/object/apply:os.system ['touch /tmp/balance_opt_tag_ran']
heights: [0.76]
