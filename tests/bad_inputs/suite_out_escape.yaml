# expect: out: '../../x' must be a relative folder
suite: case
studies: [horizon_inf.yaml]
out: ../../x
