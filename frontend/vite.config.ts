import react from '@vitejs/plugin-react';
import {defineConfig} from 'vitest/config';

// The API serves frontend/dist at "/", so the base is "/".
// In development `npm run dev` proxies /api to a locally running API.
export default defineConfig({
  base: '/',
  plugins: [react()],
  server: {
    port: 5173,
    proxy: {
      '/api': {target: 'http://127.0.0.1:8000', changeOrigin: false},
    },
  },
  build: {
    outDir: 'dist',
    sourcemap: true,
    chunkSizeWarningLimit: 2000,
  },
  test: {
    environment: 'node',
    include: ['src/**/*.test.ts', 'e2e/**/*.test.ts'],
  },
});
