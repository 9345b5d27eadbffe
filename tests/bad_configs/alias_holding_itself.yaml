# expect: nested too deeply to be a job config (over 16 levels)
physics: &x [*x]
