// tribors-cell entry point (being written in this change).
int main() { return 1; }
