typedef int ln_placeholder;
